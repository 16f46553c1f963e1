"""The app factory every service uses: lifespan parts, /live, /health, /metrics, errors, request ids.

``create_service_app`` opens the Zenoh bus (retrying until the router answers), declares the
service's liveliness token, then enters the service's own lifespan *parts* in order (each an async
context manager taking the app) and leaves them in reverse. ``/health`` is 200 only when every
registered readiness check passes, else 503 with the reasons; ``/live`` is 200 while the process
serves. Errors from the :mod:`shared.errors` tree are mapped to JSON ``{"error": {code, message}}``
once, here.

Internal services are closed by default-deny: with a stack token (``GEONAV_STACK_TOKEN``) every
request but the probes (:data:`OPEN_PATHS`) needs ``Authorization: Bearer <token>`` — checked in a
middleware, so a route, mount or docs page added later is covered without being listed. Without a
token a service refuses to bind anything but loopback (``geonav up`` always sets one). Every 401 says
``WWW-Authenticate: Bearer``.
"""

from __future__ import annotations

import hmac
import ipaddress
import logging
import time
import uuid
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import AbstractAsyncContextManager, AsyncExitStack, asynccontextmanager
from typing import Any

from fastapi import APIRouter, FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, PlainTextResponse, Response
from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.exposition import CONTENT_TYPE_LATEST
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from shared import logs, topics
from shared.bus import Bus, wait_for_router
from shared.errors import ConfigError, GeoNavError, TooManyRequests, Unauthorized
from shared.looplag import LoopLagMonitor
from shared.settings import ServiceSettings

log = logging.getLogger("geonav.service")

LifespanPart = Callable[[FastAPI], AbstractAsyncContextManager[None]]
ReadinessCheck = Callable[[], str | None]  # None when ready, else the reason


class ErrorDetail(BaseModel):
    code: str
    message: str
    details: Any | None = None


class ErrorBody(BaseModel):
    """Every error response of every service."""

    error: ErrorDetail


class HealthBody(BaseModel):
    status: str
    service: str
    instance: str
    reasons: list[str] = []


#: Reachable without the stack token: liveness, readiness and Prometheus scraping.
OPEN_PATHS = frozenset({"/live", "/health", "/metrics"})
#: What a 401 tells the client to send (RFC 6750).
BEARER_CHALLENGE = {"WWW-Authenticate": 'Bearer realm="geonav"'}

ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorBody} for code in (401, 404, 409, 413, 422, 429, 502, 503, 504)
}


class Health:
    """Readiness checks registered by lifespan parts."""

    def __init__(self) -> None:
        self._checks: dict[str, ReadinessCheck] = {}

    def add(self, name: str, check: ReadinessCheck) -> None:
        self._checks[name] = check

    def reasons(self) -> list[str]:
        out = []
        for name, check in self._checks.items():
            try:
                reason = check()
            except Exception as exc:  # a broken check means not ready, with the reason
                reason = f"check failed: {exc}"
            if reason:
                out.append(f"{name}: {reason}")
        return out


def error_response(
    status: int, code: str, message: str, details: Any = None, headers: dict[str, str] | None = None
) -> JSONResponse:
    body = ErrorBody(error=ErrorDetail(code=code, message=message, details=details))
    return JSONResponse(body.model_dump(exclude_none=True), status_code=status, headers=headers)


def is_loopback(host: str) -> bool:
    if host in ("localhost", ""):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def bearer_of(authorization: str) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header (None for any other scheme)."""
    return authorization[7:] if authorization[:7].lower() == "bearer " else None


def token_matches(given: str | None, expected: str) -> bool:
    return given is not None and hmac.compare_digest(given.encode(), expected.encode())


def check_token(value: str | None, variable: str) -> None:
    """Refuse an empty token at start-up: it would read as "auth on" and let an empty bearer pass."""
    if value is not None and not value.strip():
        raise ConfigError(f"{variable} is set but empty: give it a value or unset it")


class StackAuthMiddleware:
    """Every request but :data:`OPEN_PATHS` needs the stack token as a bearer (default deny)."""

    def __init__(self, app: ASGIApp, *, token: str) -> None:
        self.app = app
        self.token = token

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("path") in OPEN_PATHS:
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        given = bearer_of(headers.get(b"authorization", b"").decode("latin-1"))
        if not token_matches(given, self.token):
            resp = error_response(401, "unauthorized", "missing or wrong stack token", headers=BEARER_CHALLENGE)
            await resp(scope, receive, send)
            return
        await self.app(scope, receive, send)


class RequestContextMiddleware:
    """Request id (X-Request-ID in and out), body-size limit, Prometheus request metrics."""

    def __init__(self, app: ASGIApp, *, max_body_bytes: int | None, registry: CollectorRegistry) -> None:
        self.app = app
        self.max_body = max_body_bytes
        self.requests = Counter(
            "http_requests_total", "HTTP requests", ["method", "route", "status"], registry=registry
        )
        self.latency = Histogram(
            "http_request_duration_seconds",
            "HTTP request latency",
            ["method", "route"],
            registry=registry,
            buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10),
        )

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        rid = headers.get(b"x-request-id", b"").decode("latin-1")[:64] or uuid.uuid4().hex[:16]
        token = logs.request_id.set(rid)
        status_holder = {"status": 500}
        started = time.perf_counter()
        if self.max_body is not None:
            length = headers.get(b"content-length")
            if length is not None and length.isdigit() and int(length) > self.max_body:
                resp = error_response(413, "payload_too_large", f"request body exceeds {self.max_body} bytes")
                await resp(scope, receive, send)
                logs.request_id.reset(token)
                return
            receive = self._limited(receive)

        async def send_wrapper(message: Message) -> None:
            if message["type"] == "http.response.start":
                status_holder["status"] = message["status"]
                message.setdefault("headers", [])
                message["headers"] = [*message["headers"], (b"x-request-id", rid.encode("latin-1"))]
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route = scope.get("route")
            path = getattr(route, "path", "unmatched")
            self.requests.labels(scope["method"], path, str(status_holder["status"])).inc()
            self.latency.labels(scope["method"], path).observe(time.perf_counter() - started)
            logs.request_id.reset(token)

    def _limited(self, receive: Receive) -> Receive:
        seen = 0
        limit = self.max_body or 0

        async def inner() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    # An HTTPException, not PayloadTooLarge: FastAPI turns any other error raised while
                    # it reads the body into "400 There was an error parsing the body".
                    raise HTTPException(413, f"request body exceeds {limit} bytes")
            return message

        return inner


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(GeoNavError)
    async def _geonav(_: Request, exc: GeoNavError) -> JSONResponse:
        headers = None
        if isinstance(exc, TooManyRequests):
            headers = {"Retry-After": str(max(1, round(exc.retry_after)))}
        elif isinstance(exc, Unauthorized):
            headers = BEARER_CHALLENGE
        if exc.http_status >= 500:
            log.warning("%s: %s", exc.code, exc.message)
        return error_response(exc.http_status, exc.code, exc.message, exc.details, headers)

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = exc.errors()
        first = errors[0] if errors else {"loc": (), "msg": "invalid request"}
        where = ".".join(str(p) for p in first.get("loc", ()))
        details = [{"loc": [str(p) for p in e.get("loc", ())], "msg": str(e.get("msg", ""))} for e in errors[:20]]
        return error_response(422, "validation_error", f"{where}: {first.get('msg')}", details)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = {404: "not_found", 405: "method_not_allowed", 401: "unauthorized", 413: "payload_too_large"}.get(
            exc.status_code, "http_error"
        )
        headers = getattr(exc, "headers", None)
        if exc.status_code == 401:
            headers = {**BEARER_CHALLENGE, **(headers or {})}
        return error_response(exc.status_code, code, str(exc.detail), headers=headers)

    @app.exception_handler(Exception)
    async def _unhandled(_: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error")
        return error_response(500, "internal", f"internal error: {type(exc).__name__}")


def _install_probes(app: FastAPI, service: str, instance: str) -> None:
    router = APIRouter(tags=["ops"])

    @router.get("/live", response_model=HealthBody)
    async def live() -> HealthBody:
        """The process is up and serving."""
        return HealthBody(status="live", service=service, instance=instance)

    @router.get("/health", response_model=HealthBody, responses={503: {"model": HealthBody}})
    async def health() -> Response:
        """Ready: connected to the bus and every dependency warm (503 with the reasons otherwise)."""
        reasons = app.state.health.reasons()
        body = HealthBody(
            status="ok" if not reasons else "unready", service=service, instance=instance, reasons=reasons
        )
        return JSONResponse(body.model_dump(), status_code=200 if not reasons else 503)

    @router.get("/metrics", response_class=PlainTextResponse)
    async def metrics() -> Response:
        """Prometheus text exposition."""
        return Response(generate_latest(app.state.metrics_registry), media_type=CONTENT_TYPE_LATEST)

    app.include_router(router)


def create_service_app(
    service: str,
    settings: ServiceSettings,
    *,
    parts: Sequence[LifespanPart] = (),
    routers: Sequence[APIRouter] = (),
    title: str | None = None,
    description: str = "",
    version: str = "0.1.0",
    use_bus: bool = True,
    max_body_bytes: int | None = None,
    registry: CollectorRegistry | None = None,
    stack_auth: bool = True,
) -> FastAPI:
    """A FastAPI app for one service with the common lifespan and endpoints.

    ``stack_auth=False`` is for the orchestrator, whose public API has its own token
    (``GEONAV_API_TOKEN``); it still checks that the stack token it sends on is not empty.
    """
    metrics_registry = registry or CollectorRegistry()
    lag = LoopLagMonitor(metrics_registry)  # geonav_loop_lag_seconds in /metrics: what stalls the loop
    token = settings.stack_bearer()
    check_token(token, "GEONAV_STACK_TOKEN")
    if stack_auth and token is None and not is_loopback(settings.host):
        raise ConfigError(f"refusing to serve {service} on {settings.host} without GEONAV_STACK_TOKEN set")

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        logs.configure(service, settings.log_level)
        async with AsyncExitStack() as stack:
            try:
                await _start(app, stack)
            except GeoNavError as exc:
                # `geonav serve` prints this as one line instead of uvicorn's traceback.
                holder = getattr(app.state, "startup_error_holder", None)
                if holder is not None:
                    holder["error"] = exc
                raise
            log.info("%s ready on %s:%s", service, settings.host, settings.port)
            yield
        log.info("%s stopped", service)

    async def _start(app: FastAPI, stack: AsyncExitStack) -> None:
        await stack.enter_async_context(lag.running())
        if use_bus:
            bus = await wait_for_router(settings.bus, service, timeout=settings.bus.open_timeout_s)
            stack.push_async_callback(bus.close)
            app.state.bus = bus
            bus.declare_token(topics.liveliness(service, settings.instance_id))
            peer = settings.bus.mode == "peer"
            app.state.health.add("bus", lambda: None if peer or bus.connected_routers() else "no router connection")
        for part in parts:
            await stack.enter_async_context(part(app))

    app = FastAPI(title=title or f"GeoNav {service}", description=description, version=version, lifespan=lifespan)
    app.state.settings = settings
    app.state.health = Health()
    app.state.metrics_registry = metrics_registry
    app.state.bus = None
    _install_error_handlers(app)
    _install_probes(app, service, settings.instance_id)
    for r in routers:
        app.include_router(r)
    if stack_auth and token is not None:
        app.add_middleware(StackAuthMiddleware, token=token)
    app.add_middleware(RequestContextMiddleware, max_body_bytes=max_body_bytes, registry=metrics_registry)
    return app


def get_bus(app: FastAPI) -> Bus:
    bus = app.state.bus
    if bus is None:
        from shared.errors import Unavailable

        raise Unavailable("the bus is not connected")
    assert isinstance(bus, Bus)
    return bus
