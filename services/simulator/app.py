"""Simulator service app factory."""

from __future__ import annotations

from fastapi import FastAPI

from shared.service import create_service_app
from shared.settings import SimulatorSettings


def create_app(settings: SimulatorSettings | None = None) -> FastAPI:
    settings = settings or SimulatorSettings()
    return create_service_app("simulator", settings, description="Worlds, renderer, dynamics and measures.")
