"""The ``geonav`` command line (ARCHITECTURE §7)."""
