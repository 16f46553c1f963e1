"""Memory service app factory."""

from __future__ import annotations

from fastapi import FastAPI

from shared.service import create_service_app
from shared.settings import MemorySettings


def create_app(settings: MemorySettings | None = None) -> FastAPI:
    settings = settings or MemorySettings()
    return create_service_app("memory", settings, description="Schematic cognitive map and hierarchical scene graph.")
