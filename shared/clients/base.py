"""The base of every service client: one httpx.AsyncClient, errors translated at the boundary.

Clients take an optional ``transport`` (``httpx.ASGITransport(app)`` or ``MockTransport`` in tests).
A JSON error body ``{"error": {"code", "message"}}`` from a service comes back as the matching
:mod:`shared.errors` exception, so a 404 from the simulator is a ``NotFound`` in the orchestrator.
"""

from __future__ import annotations

from typing import Any, TypeVar

import httpx
from pydantic import BaseModel, ValidationError

from shared.errors import (
    Conflict,
    GeoNavError,
    InvalidInput,
    NotFound,
    PayloadTooLarge,
    TooManyRequests,
    Unauthorized,
    Unavailable,
    UpstreamError,
    UpstreamTimeout,
)

M = TypeVar("M", bound=BaseModel)

#: Idle pooled connections are dropped well before a server would close them (our servers keep them
#: ``shared.listen.SERVER_KEEP_ALIVE_S`` = 75 s); uvicorn's default is only 5 s, hence the retry below.
KEEPALIVE_EXPIRY_S = 30.0
#: Methods safe to send twice: a request that met a connection closing under it is retried once.
IDEMPOTENT = frozenset({"GET", "HEAD", "OPTIONS", "PUT", "DELETE"})
#: What a pooled connection closed by the server mid-reuse raises before any response.
STALE_CONNECTION = (httpx.ReadError, httpx.WriteError, httpx.RemoteProtocolError)

_BY_STATUS: dict[int, type[GeoNavError]] = {
    401: Unauthorized,
    404: NotFound,
    409: Conflict,
    413: PayloadTooLarge,
    422: InvalidInput,
    503: Unavailable,
}


class ServiceClient:
    service = "service"

    def __init__(
        self,
        base_url: str,
        *,
        timeout: float = 10.0,
        transport: httpx.AsyncBaseTransport | None = None,
        token: str | None = None,
    ) -> None:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.base_url = base_url.rstrip("/")
        self._http = httpx.AsyncClient(
            base_url=self.base_url,
            timeout=httpx.Timeout(timeout, connect=min(5.0, timeout)),
            transport=transport,
            headers=headers,
            limits=httpx.Limits(max_connections=64, max_keepalive_connections=32, keepalive_expiry=KEEPALIVE_EXPIRY_S),
        )

    async def aclose(self) -> None:
        await self._http.aclose()

    async def __aenter__(self) -> ServiceClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def request(
        self,
        method: str,
        path: str,
        *,
        json: Any = None,
        content: bytes | None = None,
        params: dict[str, Any] | None = None,
        headers: dict[str, str] | None = None,
        timeout: float | None = None,
    ) -> httpx.Response:
        send = {
            "json": json,
            "content": content,
            "params": params,
            "headers": headers,
            "timeout": timeout if timeout is not None else httpx.USE_CLIENT_DEFAULT,
        }
        try:
            try:
                resp = await self._http.request(method, path, **send)
            except STALE_CONNECTION:
                if method.upper() not in IDEMPOTENT:
                    raise
                resp = await self._http.request(method, path, **send)  # on a fresh connection
        except httpx.TimeoutException as exc:
            raise UpstreamTimeout(f"{self.service} did not answer {method} {path} in time") from exc
        except httpx.HTTPError as exc:
            raise Unavailable(f"{self.service} unreachable at {self.base_url}: {type(exc).__name__}") from exc
        if resp.status_code >= 400:
            raise self._error(resp)
        return resp

    async def call(self, method: str, path: str, model: type[M], **kw: Any) -> M:
        resp = await self.request(method, path, **kw)
        try:
            return model.model_validate_json(resp.content)
        except ValidationError as exc:
            raise UpstreamError(f"{self.service} answered {method} {path} with an invalid {model.__name__}") from exc

    def _error(self, resp: httpx.Response) -> GeoNavError:
        message = resp.text[:500]
        try:
            body = resp.json()
            if isinstance(body, dict) and isinstance(body.get("error"), dict):
                message = str(body["error"].get("message", message))
        except ValueError:
            pass
        text = f"{self.service}: {message}"
        if resp.status_code == 429:
            retry = resp.headers.get("Retry-After", "1")
            return TooManyRequests(text, retry_after=float(retry) if retry.replace(".", "", 1).isdigit() else 1.0)
        cls = _BY_STATUS.get(resp.status_code)
        if cls is not None:
            return cls(text)
        if resp.status_code == 504:
            return UpstreamTimeout(text)
        return UpstreamError(f"{text} (HTTP {resp.status_code})")
