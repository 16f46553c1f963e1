"""HTTP asks for another simulator replica's episode are forwarded to that replica (one hop).

Behind one Kubernetes Service any simulator replica gets any request, but only the episode's owner
(its lease in :mod:`services.simulator.durable`) may answer for it. The others raise
:class:`NotOwner`; where the owner advertises its URL (``GEONAV_SIMULATOR_ADVERTISE_URL``) this
middleware sends the request there instead and relays the answer, so no caller needs routing of its
own. An owner that does not answer (it just died, its lease still runs) is a 503 with a
``Retry-After`` of the lease's remaining time: the caller's retry then finds the episode taken over.
A forwarded request is never forwarded again (the owner that lost the episode meanwhile says 409).

Two things memory's forwarder does not: this one sits inside the stack-token check, so nothing of
an unauthenticated request is read, let alone sent on; and it keeps the body only as the route reads
it (no separate buffer, the service's body limit applies as usual), sending it on over one HTTP
client that lives as long as the app (:class:`OwnerClient`), not one per request.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
from collections.abc import AsyncIterator

import httpx
from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from shared import logs
from shared.errors import Unavailable
from shared.pglease import NotOwner
from shared.service import error_response

log = logging.getLogger("geonav.simulator.forward")

#: On a refusal: where the owner of the episode answers (set only when it advertises a URL).
OWNER_URL_HEADER = "X-GeoNav-Owner-Url"
#: On a forwarded request: the replica that forwarded it (never forwarded again).
FORWARDED_HEADER = "X-GeoNav-Forwarded-By"
#: A dead owner's address refuses at once on one host but may black-hole in a cluster: give up on
#: connecting soon, let a step (a render) take its time.
CONNECT_TIMEOUT_S = 3.0
FORWARD_TIMEOUT_S = 60.0
_HOP_HEADERS = {"host", "content-length", "connection", "transfer-encoding", "keep-alive"}
_REQUEST_ID = "x-request-id"


async def not_owner_handler(_: Request, exc: Exception) -> JSONResponse:
    """The 409 of :class:`NotOwner`, with the owner's URL in a header for :class:`ForwardToOwner`."""
    assert isinstance(exc, NotOwner)
    headers = {OWNER_URL_HEADER: exc.url} if exc.url else None
    return error_response(exc.http_status, exc.code, exc.message, exc.details, headers)


class OwnerClient:
    """The HTTP client the forwards go through, opened and closed with the app (:meth:`part`)."""

    def __init__(self) -> None:
        self._client: httpx.AsyncClient | None = None

    @property
    def client(self) -> httpx.AsyncClient:
        if self._client is None:
            raise Unavailable("the simulator is not started: no client to reach the episode's owner")
        return self._client

    @contextlib.asynccontextmanager
    async def part(self, _: FastAPI) -> AsyncIterator[None]:
        """Lifespan part: one connection pool for every forward of the app's life."""
        timeout = httpx.Timeout(FORWARD_TIMEOUT_S, connect=CONNECT_TIMEOUT_S)
        async with httpx.AsyncClient(timeout=timeout) as client:
            self._client = client
            try:
                yield
            finally:
                self._client = None


class ForwardToOwner:
    """Pure ASGI: replay the request to the owner when the app refused it with 409 naming an owner URL."""

    def __init__(self, app: ASGIApp, *, replica: str, owner_client: OwnerClient) -> None:
        self.app, self.replica, self.owner_client = app, replica, owner_client

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not _episode_path(scope["path"]) or _forwarded(scope):
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        ended = [False]

        async def tee() -> Message:  # the body as the route reads it, kept for a forward
            message = await receive()
            if message["type"] == "http.request":
                chunks.append(message.get("body", b""))
                ended[0] = not message.get("more_body", False)
            return message

        held: list[Message] = []
        owner_url: str | None = None

        async def hold(message: Message) -> None:
            nonlocal owner_url
            if message["type"] == "http.response.start" and message["status"] == 409:
                owner_url = _header(message, OWNER_URL_HEADER)
            if owner_url is None:
                await send(message)
            else:
                held.append(message)

        await self.app(scope, tee, hold)
        if owner_url is None:
            return
        try:
            while not ended[0]:  # refused before the route read all of it (under the same body limit)
                if (await tee())["type"] != "http.request":
                    break
        except HTTPException:  # too large to send on: the refusal stands
            for message in held:
                await send(message)
            return
        await self._forward(scope, b"".join(chunks), owner_url, held, send)

    async def _forward(self, scope: Scope, body: bytes, owner_url: str, refusal: list[Message], send: Send) -> None:
        headers = [(k.decode("latin-1"), v.decode("latin-1")) for k, v in scope["headers"]]
        headers = [(k, v) for k, v in headers if k.lower() not in _HOP_HEADERS and k.lower() != _REQUEST_ID]
        # the owner logs the request under this replica's id for it: one id across the hop
        headers += [(FORWARDED_HEADER, self.replica), (_REQUEST_ID, logs.request_id.get())]
        query = scope.get("query_string", b"").decode("latin-1")
        url = owner_url.rstrip("/") + scope["path"] + (f"?{query}" if query else "")
        try:
            resp = await self.owner_client.client.request(scope["method"], url, headers=headers, content=body)
        except httpx.HTTPError as exc:
            left = _retry_after(refusal)
            log.info("owner at %s did not answer (%s); its lease runs %.1f s more", owner_url, exc, left)
            answer = error_response(
                503,
                "unavailable",
                f"the episode's owner at {owner_url} does not answer ({type(exc).__name__}); retry after its lease",
                {"owner_url": owner_url, "retry_after_s": left},
                {"Retry-After": str(max(1, math.ceil(left)))},
            )
            await answer(scope, _no_body, send)
            return
        out = [  # the request id goes back once, from this replica's context middleware
            (k.encode("latin-1"), v.encode("latin-1"))
            for k, v in resp.headers.items()
            if k.lower() not in _HOP_HEADERS and k.lower() != _REQUEST_ID
        ]
        out.append((b"content-length", str(len(resp.content)).encode()))
        await send({"type": "http.response.start", "status": resp.status_code, "headers": out})
        await send({"type": "http.response.body", "body": resp.content})


def install(app: FastAPI, *, replica: str, owner_client: OwnerClient) -> None:
    """Forward the app's episode routes to their owners (``owner_client.part`` is one of its lifespan parts).

    The middleware goes innermost (next to the exception handlers), not on top as ``add_middleware``
    puts it: the stack-token check and the body limit run before it, and it sees NotOwner's 409."""
    app.add_exception_handler(NotOwner, not_owner_handler)
    app.add_middleware(ForwardToOwner, replica=replica, owner_client=owner_client)
    app.user_middleware.append(app.user_middleware.pop(0))


def _episode_path(path: str) -> bool:
    return path == "/v1/episodes" or path.startswith("/v1/episodes/")


def _forwarded(scope: Scope) -> bool:
    name = FORWARDED_HEADER.lower().encode()
    return any(k.lower() == name for k, _ in scope["headers"])


def _header(message: Message, name: str) -> str | None:
    want = name.lower().encode()
    for k, v in message.get("headers", []):
        if k.lower() == want:
            return str(v.decode("latin-1"))
    return None


def _retry_after(refusal: list[Message]) -> float:
    body = b"".join(m.get("body", b"") for m in refusal if m["type"] == "http.response.body")
    try:
        return float(json.loads(body)["error"]["details"]["retry_after_s"])
    except (ValueError, KeyError, TypeError):
        return 1.0


async def _no_body() -> Message:
    return {"type": "http.request", "body": b"", "more_body": False}
