"""The ``mixed`` layout family (being written)."""
