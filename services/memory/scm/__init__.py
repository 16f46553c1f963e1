"""The schematic cognitive map: state (trajectory, explored area), rendering, array layers."""
