"""ServiceClient and a connection the server closes under it: idempotent requests are sent again once."""

from __future__ import annotations

import httpx
import pytest

from shared.clients.base import ServiceClient
from shared.errors import Unavailable

pytestmark = pytest.mark.anyio


def flaky(failures: int, exc: type[httpx.TransportError] = httpx.ReadError) -> tuple[httpx.MockTransport, list[str]]:
    """A transport whose first ``failures`` requests die as on a stale keep-alive connection."""
    seen: list[str] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request.method)
        if len(seen) <= failures:
            raise exc("connection closed by peer", request=request)
        return httpx.Response(200, json={"ok": True})

    return httpx.MockTransport(handler), seen


@pytest.mark.parametrize("method", ["GET", "PUT", "DELETE"])
@pytest.mark.parametrize("exc", [httpx.ReadError, httpx.RemoteProtocolError, httpx.WriteError])
async def test_an_idempotent_request_is_sent_again_after_a_stale_connection(method, exc):
    transport, seen = flaky(1, exc)
    async with ServiceClient("http://svc", transport=transport) as client:
        resp = await client.request(method, "/x")
    assert resp.status_code == 200 and seen == [method, method]


async def test_a_post_is_never_sent_twice():
    transport, seen = flaky(1)
    async with ServiceClient("http://svc", transport=transport) as client:
        with pytest.raises(Unavailable, match="ReadError"):
            await client.request("POST", "/x", json={})
    assert seen == ["POST"]


async def test_only_one_retry_then_a_clear_error():
    transport, seen = flaky(5)
    async with ServiceClient("http://svc", transport=transport) as client:
        with pytest.raises(Unavailable, match="unreachable at http://svc"):
            await client.request("GET", "/x")
    assert seen == ["GET", "GET"]


async def test_a_refused_connection_is_not_retried():
    transport, seen = flaky(5, httpx.ConnectError)
    async with ServiceClient("http://svc", transport=transport) as client:
        with pytest.raises(Unavailable, match="ConnectError"):
            await client.request("GET", "/x")
    assert seen == ["GET"]
