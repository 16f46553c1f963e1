"""The ``suburban`` layout family (being written)."""
