"""Developer tools of the perception service (GPU benchmark, tiny offline models)."""
