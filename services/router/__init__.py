"""The Zenoh router: a Python session in mode "router" (no zenohd needed)."""
