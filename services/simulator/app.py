"""Simulator service app factory.

Lifespan parts: ``world`` loads (or first generates) the dataset in a worker thread while the app
already serves ``/live`` and a 503 ``/health``; a world that cannot be loaded keeps ``/health`` at
503 with ``world: failed: <file, field, why>`` (see :mod:`services.simulator.readiness`), so a waiting
side can stop at once. ``zenoh`` wires the observation publisher and the step/republish queryables
onto the bus (when the app has one). With a shared log (replicas), HTTP asks for an episode another
replica owns are forwarded to it (:mod:`services.simulator.forward`, its client a part of its own).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator
from typing import TYPE_CHECKING

from fastapi import FastAPI

from services.simulator.api import router
from services.simulator.core import Simulator
from services.simulator.forward import OwnerClient
from services.simulator.forward import install as install_forwarding
from services.simulator.frame_store import FrameStore
from services.simulator.loading import load_dataset
from services.simulator.readiness import WORLD_CHECK, world_readiness
from services.simulator.state import SimMetrics, SimState
from services.simulator.zenoh_io import ObservationPublisher, declare_rpcs
from shared.errors import GeoNavError
from shared.service import LifespanPart, create_service_app
from shared.settings import SimulatorSettings

if TYPE_CHECKING:
    from services.simulator.durable import SimLog

log = logging.getLogger("geonav.simulator")


def _world_part(settings: SimulatorSettings) -> LifespanPart:
    @contextlib.asynccontextmanager
    async def part(app: FastAPI) -> AsyncIterator[None]:
        state: SimState = app.state.sim
        logs: list[SimLog] = []  # the replica's shared log, when a database is configured

        async def load() -> None:
            t0 = time.monotonic()
            try:
                ds = await asyncio.to_thread(load_dataset, settings, lambda msg: log.info("world: %s", msg))
                if settings.database_url is not None:  # replicas: episodes logged under leases
                    from services.simulator.durable import SimLog  # psycopg only here

                    dsn = settings.database_url.get_secret_value()
                    sim_log = await asyncio.to_thread(
                        SimLog, dsn, settings.owner_id, settings.lease_s, url=settings.advertise_url
                    )
                    logs.append(sim_log)
                sim = Simulator(
                    ds,
                    max_episodes=settings.max_episodes,
                    frame_noise_sigma=settings.frame_noise_sigma,
                    durable=logs[0] if logs else None,
                )
            except GeoNavError as exc:
                state.error = exc.message
                log.error("world not loaded: %s", exc.message)
                return
            except Exception as exc:  # a bug, not bad input: keep the reason visible in /health
                state.error = f"{type(exc).__name__}: {exc}"
                log.exception("world not loaded")
                return
            state.simulator = sim
            log.info(
                "world ready: %d maps, %d episodes in %.1f s",
                len(ds.map_names()),
                len(ds.episodes()),
                time.monotonic() - t0,
            )
            if logs:
                from services.simulator.durable import keep_leases

                await keep_leases(logs[0], sim.lost)

        app.state.health.add(WORLD_CHECK, lambda: world_readiness(state.error, state.simulator is not None))
        task = asyncio.create_task(load())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            for sim_log in logs:  # hand the episodes back: another replica takes them on at once
                with contextlib.suppress(GeoNavError):
                    sim_log.release_all()
                sim_log.close()

    return part


@contextlib.asynccontextmanager
async def _zenoh_part(app: FastAPI) -> AsyncIterator[None]:
    settings: SimulatorSettings = app.state.settings
    state: SimState = app.state.sim
    bus = app.state.bus
    if bus is not None:
        if settings.publish_observations:
            store = FrameStore() if settings.frames_by_reference else None
            if store is not None:
                store.serve(bus)
            state.publisher = ObservationPublisher(bus, settings.frame_encoding, settings.jpeg_quality, store)
        declare_rpcs(bus, state)
    yield


def create_app(settings: SimulatorSettings | None = None, *, use_bus: bool = True) -> FastAPI:
    settings = settings or SimulatorSettings()
    replicas = settings.database_url is not None  # an episode may be another replica's: forward to it
    owner_client = OwnerClient()
    app = create_service_app(
        "simulator",
        settings,
        parts=[_world_part(settings), _zenoh_part, *([owner_client.part] if replicas else [])],
        routers=[router],
        description="Worlds (synthetic cities, CityNav loader), renderer, dynamics, measures.",
        use_bus=use_bus,
        max_body_bytes=1 << 20,
    )
    app.state.sim = SimState(SimMetrics(app.state.metrics_registry))
    if replicas:
        install_forwarding(app, replica=settings.owner_id, owner_client=owner_client)
    return app
