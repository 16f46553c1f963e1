"""The one exception tree of the stack, mapped to HTTP once (in ``shared.service``).

::

    GeoNavError                      500 internal
    ├── ConfigError                  500 config_error      (bad settings; CLIs exit non-zero)
    ├── InvalidInput                 422 invalid_input
    │   ├── DatasetError             422 dataset_error     (names file, record, field)
    │   └── PayloadTooLarge          413 payload_too_large
    ├── NotFound                     404 not_found
    ├── Conflict                     409 conflict
    ├── Unauthorized                 401 unauthorized
    ├── TooManyRequests              429 too_many_requests (retry_after seconds)
    ├── Unavailable                  503 unavailable       (not ready, dependency down)
    ├── UpstreamError                502 upstream_error    (another service answered badly)
    │   └── UpstreamTimeout          504 upstream_timeout
    └── BusError                     503 bus_error
        └── BusTimeout               504 bus_timeout

Library errors (zenoh, httpx, torch, sqlite) are translated at the boundary with ``raise ... from``.
"""

from __future__ import annotations


class GeoNavError(Exception):
    code = "internal"
    http_status = 500

    def __init__(self, message: str, *, details: object | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.details = details


class ConfigError(GeoNavError):
    code = "config_error"


class InvalidInput(GeoNavError):
    code = "invalid_input"
    http_status = 422


class DatasetError(InvalidInput):
    """A dataset file that cannot be read: the message names the file, the record and the field."""

    code = "dataset_error"

    def __init__(self, file: str, message: str, *, record: str | None = None, field: str | None = None) -> None:
        where = file
        if record is not None:
            where += f" record {record}"
        if field is not None:
            where += f" field {field!r}"
        super().__init__(f"{where}: {message}")
        self.file, self.record, self.field = file, record, field


class PayloadTooLarge(InvalidInput):
    code = "payload_too_large"
    http_status = 413


class NotFound(GeoNavError):
    code = "not_found"
    http_status = 404


class Conflict(GeoNavError):
    code = "conflict"
    http_status = 409


class Unauthorized(GeoNavError):
    code = "unauthorized"
    http_status = 401


class TooManyRequests(GeoNavError):
    code = "too_many_requests"
    http_status = 429

    def __init__(self, message: str, *, retry_after: float = 1.0) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class Unavailable(GeoNavError):
    code = "unavailable"
    http_status = 503


class UpstreamError(GeoNavError):
    code = "upstream_error"
    http_status = 502


class UpstreamTimeout(UpstreamError):
    code = "upstream_timeout"
    http_status = 504


class BusError(GeoNavError):
    code = "bus_error"
    http_status = 503


class BusTimeout(BusError):
    code = "bus_timeout"
    http_status = 504
