"""The hierarchical scene graph: nodes, merging, rule edges, rows, the query executor."""
