"""Orchestrator service: the public REST API and the episode runner."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from prometheus_client import Counter, Gauge

from services.orchestrator.api.episodes import router as episodes_router
from services.orchestrator.api.pages import mount_viewer
from services.orchestrator.backends import Backends
from services.orchestrator.events import EventHub
from services.orchestrator.readiness import StoreReadiness
from services.orchestrator.runner.pool import RunPool
from services.orchestrator.storage import open_store
from shared.errors import ConfigError
from shared.service import check_token, create_service_app, get_bus, is_loopback
from shared.settings import OrchestratorSettings

DESCRIPTION = """
Submit language-goal navigation episodes and watch them run.

An episode is a dataset episode (`"<map>:<object_id>:<description_id>"`) or a custom task (a map,
an instruction, a start pose). Runs are queued (bounded; 429 with Retry-After when full), persisted
(SQLite, or PostgreSQL when `GEONAV_ORCHESTRATOR_DATABASE_URL` is set) and survive a restart.
When `GEONAV_API_TOKEN` is set, every `/v1` route needs `Authorization: Bearer <token>` (a GET
also takes `?access_token=`; a 401 says `WWW-Authenticate: Bearer`); the probes (`/live`,
`/health`, `/metrics`), this schema with its docs and the viewer's static pages are public. An
empty `GEONAV_API_TOKEN` is refused at start-up.
"""


def _runtime(settings: OrchestratorSettings):  # type: ignore[no-untyped-def]
    @asynccontextmanager
    async def part(app: FastAPI) -> AsyncIterator[None]:
        store = open_store(settings)
        app.state.health.add("store", StoreReadiness(store))  # 503 with the reason while the database is down
        registry = app.state.metrics_registry
        dropped = Counter(
            "orchestrator_acks_dropped_total", "Memory acks not counted, by reason", ["reason"], registry=registry
        )
        backends = Backends(settings, get_bus(app), on_ack_drop=lambda why: dropped.labels(why).inc())
        await backends.start()
        hub = EventHub(store, settings.owner_id)
        pool = RunPool(settings, store, hub, backends)
        Gauge("geonav_episodes_queued", "episodes waiting to run", registry=registry).set_function(pool.queue_depth)
        Gauge("geonav_episodes_running", "episodes running", registry=registry).set_function(
            lambda: len(pool.running())
        )
        app.state.store, app.state.backends, app.state.hub, app.state.pool = store, backends, hub, pool
        await pool.start()
        try:
            yield
        finally:
            await pool.stop()
            await backends.close()
            store.close()

    return part


def create_app(settings: OrchestratorSettings | None = None) -> FastAPI:
    settings = settings or OrchestratorSettings()
    check_token(settings.api_token.get_secret_value() if settings.api_token is not None else None, "GEONAV_API_TOKEN")
    if settings.api_token is None and not is_loopback(settings.host):
        raise ConfigError(f"refusing to serve on {settings.host} without GEONAV_API_TOKEN set")
    app = create_service_app(
        "orchestrator",
        settings,
        parts=[_runtime(settings)],
        routers=[episodes_router],
        title="GeoNav API",
        description=DESCRIPTION,
        max_body_bytes=settings.max_body_bytes,
        stack_auth=False,  # the public API: GEONAV_API_TOKEN (api/deps.py), not the stack token
    )
    app.state.store = app.state.pool = app.state.hub = app.state.backends = None
    mount_viewer(app)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST"],
            allow_headers=["Authorization", "Content-Type", "Idempotency-Key", "Last-Event-ID"],
        )
    return app
