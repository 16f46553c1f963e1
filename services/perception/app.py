"""Perception service (dispatcher) app factory."""

from __future__ import annotations

from fastapi import FastAPI

from shared.service import create_service_app
from shared.settings import PerceptionSettings


def create_app(settings: PerceptionSettings | None = None) -> FastAPI:
    settings = settings or PerceptionSettings()
    return create_service_app("perception", settings, description="Dispatches frames to perception workers.")
