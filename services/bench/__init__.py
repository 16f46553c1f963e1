"""Benchmarks (``geonav bench ...``): measured, reported with the machine and the command; not tests."""
