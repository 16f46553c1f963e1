"""services/simulator/forward.py on two real uvicorn servers on loopback: a front app that refuses
with NotOwner as a simulator replica does, and an "owner" that echoes what reached it.

What the integration test (tests/integration/test_simulator_replicas.py) does not show cheaply: the
stack token is checked before anything is forwarded, a body the route never read is still sent on
whole, a body over the limit is refused, not forwarded, and a dead owner is a 503 whose Retry-After
is the lease's remaining time, all through one client kept for the app's life.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator

import httpx
import pytest
import uvicorn
from fastapi import APIRouter, FastAPI, Request

from services.bench.procs import free_port
from services.simulator.forward import FORWARDED_HEADER, OwnerClient, install
from shared.pglease import NotOwner
from shared.service import create_service_app
from shared.settings import ServiceSettings

pytestmark = [pytest.mark.anyio]

TOKEN = "forward-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
LIMIT = 4096


@contextlib.asynccontextmanager
async def serving(app: FastAPI) -> AsyncIterator[str]:
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="on"))
    task = asyncio.create_task(server.serve())
    deadline = time.monotonic() + 30
    while not server.started:
        assert not task.done() and time.monotonic() < deadline, "server did not start"
        await asyncio.sleep(0.01)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        await task


def owner_app(seen: list[dict[str, str]]) -> FastAPI:
    app = FastAPI()

    @app.api_route("/v1/episodes/{episode_id}/{what}", methods=["GET", "POST"])
    async def echo(request: Request, episode_id: str, what: str) -> dict[str, str]:
        body = (await request.body()).decode()
        got = {
            "episode": episode_id,
            "what": what,
            "body": body,
            "query": request.url.query,
            "auth": request.headers.get("authorization", ""),
            "forwarded_by": request.headers.get(FORWARDED_HEADER, ""),
            "request_id": request.headers.get("x-request-id", ""),
        }
        seen.append(got)
        return got

    return app


def front_app(owner_url: str | None, left_s: float = 4.2) -> FastAPI:
    """A replica that owns nothing: every episode route refuses, naming ``owner_url``; ``/raw``
    refuses before it reads the body."""
    router = APIRouter()

    @router.post("/v1/episodes/{episode_id}/step")
    async def step(episode_id: str, body: dict[str, str]) -> dict[str, str]:
        raise NotOwner(episode_id, "s-a", left_s, owner_url, what="simulator")

    @router.post("/v1/episodes/{episode_id}/raw")
    async def raw(episode_id: str) -> dict[str, str]:
        raise NotOwner(episode_id, "s-a", left_s, owner_url, what="simulator")

    @router.get("/v1/episodes/{episode_id}/metrics")
    async def metrics(episode_id: str) -> dict[str, str]:
        raise NotOwner(episode_id, "s-a", left_s, owner_url, what="simulator")

    settings = ServiceSettings(stack_token=TOKEN)  # type: ignore[call-arg]
    owner_client = OwnerClient()
    app = create_service_app(
        "simulator", settings, parts=[owner_client.part], routers=[router], use_bus=False, max_body_bytes=LIMIT
    )
    install(app, replica="s-b", owner_client=owner_client)
    return app


async def test_asks_are_forwarded_once_with_the_token_and_the_whole_body():
    seen: list[dict[str, str]] = []
    async with (
        serving(owner_app(seen)) as owner,
        serving(front_app(owner)) as front,
        httpx.AsyncClient(timeout=30, headers=AUTH) as http,
    ):
        r = await http.post(
            f"{front}/v1/episodes/run-1/step?x=1", json={"action": "north"}, headers={"X-Request-ID": "rid-1"}
        )
        assert r.status_code == 200, r.text
        assert r.headers.get_list("x-request-id") == ["rid-1"]  # one id across the hop, sent back once
        assert r.json() == {
            "episode": "run-1",
            "what": "step",
            "body": '{"action":"north"}',
            "query": "x=1",
            "auth": AUTH["Authorization"],  # the owner checks the caller's token again
            "forwarded_by": "s-b",
            "request_id": "rid-1",
        }
        unread = "y" * 3000  # the route refused before reading it: still sent on whole
        r = await http.post(f"{front}/v1/episodes/run-1/raw", content=unread)
        assert r.status_code == 200 and r.json()["body"] == unread
        assert (await http.get(f"{front}/v1/episodes/run-1/metrics")).json()["what"] == "metrics"
        assert len(seen) == 3
        # no token, or a body over the limit: refused here, nothing reaches the owner
        assert (await http.get(f"{front}/v1/episodes/run-1/metrics", headers={"Authorization": ""})).status_code == 401
        assert (await http.post(f"{front}/v1/episodes/run-1/raw", content="z" * (LIMIT + 1))).status_code == 413
        # already forwarded once: the refusal itself comes back, never a second hop
        hop = await http.get(f"{front}/v1/episodes/run-1/metrics", headers={FORWARDED_HEADER: "s-c"})
        assert hop.status_code == 409 and hop.json()["error"]["details"]["owner_url"] == owner
        assert len(seen) == 3


async def test_a_dead_owner_is_a_503_for_the_rest_of_its_lease_and_no_url_is_the_409():
    dead = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    async with (
        serving(front_app(dead, left_s=4.2)) as front,
        serving(front_app(None)) as alone,
        httpx.AsyncClient(timeout=30, headers=AUTH) as http,
    ):
        r = await http.post(f"{front}/v1/episodes/run-1/step", json={"action": "north"})
        assert r.status_code == 503 and r.headers["Retry-After"] == "5"
        assert r.json()["error"]["details"] == {"owner_url": dead, "retry_after_s": 4.2}
        r = await http.post(f"{alone}/v1/episodes/run-1/step", json={"action": "north"})
        assert r.status_code == 409 and "owned by simulator replica 's-a'" in r.text
