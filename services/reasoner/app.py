"""Reasoner service app factory.

The reasoner is built when the app is (not in the lifespan), so tests can drive it through
``httpx.ASGITransport`` without a bus; the lifespan starts the default backend (the hf backend's
model loads and warms up in the background, ``/health`` 503 until it is warm) and closes it.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import httpx
from fastapi import FastAPI
from prometheus_client import CollectorRegistry

from services.reasoner.api import router
from services.reasoner.service import Reasoner
from shared.service import create_service_app
from shared.settings import ReasonerSettings


def create_app(
    settings: ReasonerSettings | None = None,
    *,
    llm_transport: httpx.AsyncBaseTransport | None = None,
    use_bus: bool = True,
) -> FastAPI:
    settings = settings or ReasonerSettings()
    registry = CollectorRegistry()
    reasoner = Reasoner(settings, registry, transport=llm_transport)

    @asynccontextmanager
    async def lifecycle(_app: FastAPI) -> AsyncIterator[None]:
        await reasoner.start()  # a bad hf model directory fails the start with one line
        try:
            yield
        finally:
            await reasoner.aclose()

    app = create_service_app(
        "reasoner",
        settings,
        parts=[lifecycle],
        routers=[router],
        description="Instruction parser, stage scheduler, stage policies, op chains; offline and LLM backends.",
        use_bus=use_bus,
        max_body_bytes=settings.max_body_bytes,
        registry=registry,
    )
    app.state.reasoner = reasoner
    app.state.health.add("backend", reasoner.readiness)
    return app
