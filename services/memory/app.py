"""Memory service app factory: the store, the episode manager, the bus subscription, the HTTP API."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from services.memory import api
from services.memory.forward import ForwardToOwner, not_owner_handler
from services.memory.ingest import consume
from services.memory.manager import AckSink, BusAcks, EpisodeManager, NoAcks
from services.memory.metrics import MemoryMetrics
from services.memory.ownership import Leases, NotOwner, Ownership, SoleOwner
from services.memory.store import AsyncStore
from shared import topics
from shared.service import create_service_app
from shared.settings import MemorySettings

log = logging.getLogger("geonav.memory")

SUBSCRIPTION_QUEUE = 4096


@asynccontextmanager
async def memory_part(app: FastAPI) -> AsyncIterator[None]:
    """Open the store, rebuild every episode, then start taking detections from the bus."""
    settings: MemorySettings = app.state.settings
    metrics = MemoryMetrics(app.state.metrics_registry)
    store, ownership = await open_store(settings)
    bus = app.state.bus
    acks: AckSink = BusAcks(bus) if bus is not None else NoAcks()
    manager = EpisodeManager(store, settings, metrics, acks, ownership)
    app.state.memory = manager
    app.state.health.add("store", lambda: None if manager.ready else "restoring episodes")
    task: asyncio.Task[None] | None = None
    try:
        await manager.restore()
        ownership.start(manager.lost)
        if bus is not None:
            sub = bus.subscribe(topics.detections_all(), maxsize=SUBSCRIPTION_QUEUE)
            metrics.watch_subscription(sub)
            task = asyncio.create_task(consume(sub, manager, metrics), name="memory-ingest")
        where = "a shared database" if ownership.shared else settings.resolved_db_path()
        log.info("memory store %s (owner %s)", where, settings.owner_id)
        yield
    finally:
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        await manager.drain()  # the applies of acknowledged steps still write their snapshots
        await ownership.stop()  # hand the leases back: another replica takes them on at once
        await store.close()


async def open_store(settings: MemorySettings) -> tuple[AsyncStore, Ownership]:
    """The replica's own SQLite file, or the log shared by replicas in PostgreSQL with its leases."""
    if settings.database_url is None:
        return await AsyncStore.open(settings.resolved_db_path(), settings.sqlite_synchronous), SoleOwner()
    from services.memory.pgstore import PgStore  # psycopg only where a database is configured

    dsn = settings.database_url.get_secret_value()
    store = await AsyncStore.open_with(lambda: PgStore(dsn, settings.owner_id, settings.advertise_url))
    assert isinstance(store.store, PgStore)
    return store, Leases(store, store.store, settings.lease_s)


def create_app(settings: MemorySettings | None = None, *, use_bus: bool = True) -> FastAPI:
    settings = settings or MemorySettings()
    app = create_service_app(
        "memory",
        settings,
        parts=[memory_part],
        routers=[api.router],
        description="Schematic cognitive map and hierarchical scene graph.",
        use_bus=use_bus,
        max_body_bytes=settings.max_body_bytes,
    )
    if settings.database_url is not None:  # replicas: asks for another's episode go to it
        app.add_exception_handler(NotOwner, not_owner_handler)
        app.add_middleware(ForwardToOwner, replica=settings.owner_id, max_body_bytes=settings.max_body_bytes)
    return app
