"""PerceptionClient against the real routes (ASGI transport, a stub dispatcher)."""

from __future__ import annotations

import httpx
import pytest
from fastapi import FastAPI

from services.perception.api import router
from services.perception.episodes import EpisodeConfigs
from shared.clients.perception import PerceptionClient
from shared.errors import InvalidInput, NotFound, TooManyRequests, Unavailable
from shared.schemas.detection import WorkerStatus, WorkersView
from shared.service import _install_error_handlers

pytestmark = pytest.mark.anyio


class StubDispatcher:
    def view(self) -> WorkersView:
        return WorkersView(workers=[WorkerStatus(worker_id="w1", usable=True, inflight=1)], queued=2, inflight=1)


def _app(max_episodes: int = 10, dispatcher: object | None = StubDispatcher()) -> FastAPI:
    app = FastAPI()
    _install_error_handlers(app)
    app.include_router(router)
    app.state.episode_configs = EpisodeConfigs(max_episodes)
    app.state.dispatcher = dispatcher

    @app.get("/health")
    async def health() -> dict[str, str]:
        if app.state.dispatcher is None:
            raise Unavailable("no perception worker is alive")
        return {"status": "ok"}

    return app


def _client(app: FastAPI) -> PerceptionClient:
    return PerceptionClient("http://perception", transport=httpx.ASGITransport(app=app))


async def test_episode_round_trip_and_errors():
    app = _app(max_episodes=1)
    async with _client(app) as c:
        assert (await c.set_episode("ep-1", ["white car"])).labels == ["white car"]
        assert (await c.episode("ep-1")).labels == ["white car"]
        assert app.state.episode_configs.labels_for("ep-1") == ("white car",)
        with pytest.raises(TooManyRequests):
            await c.set_episode("ep-2", ["car"])
        with pytest.raises(InvalidInput):
            await c.set_episode("ep-1", ["x" * 101])
        await c.clear_episode("ep-1")
        await c.clear_episode("ep-1")  # missing is fine by default
        with pytest.raises(NotFound):
            await c.clear_episode("ep-1", missing_ok=False)
        with pytest.raises(NotFound):
            await c.episode("ep-1")


async def test_workers_and_readiness():
    app = _app()
    async with _client(app) as c:
        view = await c.workers()
        assert view.queued == 2 and view.workers[0].worker_id == "w1"
        assert await c.ready()
        app.state.dispatcher = None
        assert not await c.ready()
        with pytest.raises(Unavailable):
            await c.workers()


def test_labels_default_to_every_class_and_are_deduplicated():
    configs = EpisodeConfigs(5)
    assert "car" in configs.labels_for("unknown")
    from shared.schemas.detection import PerceptionEpisodeConfig

    configs.put("e", PerceptionEpisodeConfig(labels=["car", " car ", "road"]))
    assert configs.labels_for("e") == ("car", "road")
    configs.put("empty", PerceptionEpisodeConfig(labels=[]))
    assert configs.labels_for("empty") == configs.labels_for("unknown")
