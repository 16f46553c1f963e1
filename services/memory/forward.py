"""HTTP asks for another replica's episode are forwarded to that replica (one hop).

Behind one Kubernetes Service any memory replica gets any request, but only the episode's owner
holds it in memory (:mod:`services.memory.ownership`). The others answer :class:`NotOwner`, and
where the owner advertises its URL (``GEONAV_MEMORY_ADVERTISE_URL``) this middleware sends the
request there instead and relays the answer, so the orchestrator needs no routing of its own. It
wraps the whole app, so the request reaching the owner is the one the caller sent (its stack token
included) and the owner checks it again; a forwarded request is never forwarded a second time. An
owner that does not answer (it just died, its lease still runs) is a 503 with a ``Retry-After`` of
the lease's remaining time: the caller's retry then finds the episode taken over.

The body is buffered to be sent again (up to the service's body limit; a larger one goes through
unbuffered, to be refused by the limit inside).
"""

from __future__ import annotations

import json
import logging
import math

import httpx
from fastapi import Request
from fastapi.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from services.memory.ownership import NotOwner
from shared.service import error_response

log = logging.getLogger("geonav.memory.forward")

#: On an answer: where the owner of the episode answers (set only with an advertised URL).
OWNER_URL_HEADER = "X-GeoNav-Owner-Url"
#: On a forwarded request: the replica that forwarded it (never forwarded again).
FORWARDED_HEADER = "X-GeoNav-Forwarded-By"
FORWARD_TIMEOUT_S = 60.0
_HOP_HEADERS = {"host", "content-length", "connection", "transfer-encoding", "keep-alive"}


async def not_owner_handler(_: Request, exc: Exception) -> JSONResponse:
    """The 409 of :class:`NotOwner`, with the owner's URL in a header for :class:`ForwardToOwner`."""
    assert isinstance(exc, NotOwner)
    headers = {OWNER_URL_HEADER: exc.url} if exc.url else None
    return error_response(exc.http_status, exc.code, exc.message, exc.details, headers)


class ForwardToOwner:
    """Pure ASGI: replay the request to the owner when the app answered 409 naming an owner URL."""

    def __init__(self, app: ASGIApp, *, replica: str, max_body_bytes: int) -> None:
        self.app, self.replica, self.max_body = app, replica, max_body_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not scope["path"].startswith("/v1/episodes/") or _forwarded(scope):
            await self.app(scope, receive, send)
            return
        chunks, complete = await _buffer(receive, self.max_body)
        if not complete:  # too large to hold: the limit inside refuses it
            await self.app(scope, _replay(chunks, receive, more=True), send)
            return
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

        await self.app(scope, _replay(chunks, receive, more=False), hold)
        if owner_url is not None:
            await self._forward(scope, b"".join(chunks), owner_url, held, send)

    async def _forward(self, scope: Scope, body: bytes, owner_url: str, refusal: list[Message], send: Send) -> None:
        headers = [(k.decode("latin-1"), v.decode("latin-1")) for k, v in scope["headers"]]
        headers = [(k, v) for k, v in headers if k.lower() not in _HOP_HEADERS] + [(FORWARDED_HEADER, self.replica)]
        url = owner_url.rstrip("/") + scope["path"]
        query = scope.get("query_string", b"").decode("latin-1")
        try:
            async with httpx.AsyncClient(timeout=FORWARD_TIMEOUT_S) as client:
                resp = await client.request(
                    scope["method"], url + (f"?{query}" if query else ""), headers=headers, content=body
                )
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
        out = [
            (k.encode("latin-1"), v.encode("latin-1")) for k, v in resp.headers.items() if k.lower() not in _HOP_HEADERS
        ]
        out.append((b"content-length", str(len(resp.content)).encode()))
        await send({"type": "http.response.start", "status": resp.status_code, "headers": out})
        await send({"type": "http.response.body", "body": resp.content})


def _forwarded(scope: Scope) -> bool:
    name = FORWARDED_HEADER.lower().encode()
    return any(k.lower() == name for k, _ in scope["headers"])


def _header(message: Message, name: str) -> str | None:
    want = name.lower().encode()
    for k, v in message.get("headers", []):
        if k.lower() == want:
            return str(v.decode("latin-1"))
    return None


async def _buffer(receive: Receive, limit: int) -> tuple[list[bytes], bool]:
    """The body's chunks, and whether that is all of it (False once it passed ``limit``)."""
    chunks: list[bytes] = []
    size = 0
    while True:
        message = await receive()
        if message["type"] != "http.request":
            return chunks, True
        chunks.append(message.get("body", b""))
        size += len(chunks[-1])
        if not message.get("more_body", False):
            return chunks, True
        if size > limit:
            return chunks, False


def _replay(chunks: list[bytes], receive: Receive, *, more: bool) -> Receive:
    """The buffered chunks again, then (``more``: the body goes on) whatever the client still sends."""
    pending = list(chunks) or [b""]

    async def inner() -> Message:
        if pending:
            body = pending.pop(0)
            return {"type": "http.request", "body": body, "more_body": bool(pending) or more}
        return await receive()

    return inner


def _retry_after(refusal: list[Message]) -> float:
    body = b"".join(m.get("body", b"") for m in refusal if m["type"] == "http.response.body")
    try:
        return float(json.loads(body)["error"]["details"]["retry_after_s"])
    except (ValueError, KeyError, TypeError):
        return 1.0


async def _no_body() -> Message:
    return {"type": "http.request", "body": b"", "more_body": False}
