"""Async HTTP clients of the services (one module per service); all share :class:`ServiceClient`."""
