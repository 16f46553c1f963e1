"""Perception service (dispatcher) app factory: ``geonav serve perception``."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from services.perception.api import router
from services.perception.dispatcher import Dispatcher
from services.perception.dispatcher_metrics import DispatcherMetrics
from services.perception.episodes import EpisodeConfigs
from shared.service import create_service_app, get_bus
from shared.settings import PerceptionSettings


def create_app(settings: PerceptionSettings | None = None) -> FastAPI:
    settings = settings or PerceptionSettings()
    configs = EpisodeConfigs(settings.max_episodes)

    @asynccontextmanager
    async def dispatcher_part(app: FastAPI) -> AsyncIterator[None]:
        dispatcher = Dispatcher(
            get_bus(app), settings, DispatcherMetrics(app.state.metrics_registry), configs.labels_for
        )
        dispatcher.start()
        app.state.dispatcher = dispatcher
        app.state.health.add("workers", dispatcher.readiness)
        try:
            yield
        finally:
            app.state.dispatcher = None
            await dispatcher.close()

    app = create_service_app(
        "perception",
        settings,
        parts=[dispatcher_part],
        routers=[router],
        description="Dispatches frames to perception workers and publishes their detections in step order.",
        max_body_bytes=1 << 20,  # a label config is a few kB; without a cap any body was read whole
    )
    app.state.episode_configs = configs
    return app
