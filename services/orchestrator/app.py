"""Orchestrator service app factory."""

from __future__ import annotations

from fastapi import FastAPI

from shared.service import create_service_app
from shared.settings import OrchestratorSettings


def create_app(settings: OrchestratorSettings | None = None) -> FastAPI:
    settings = settings or OrchestratorSettings()
    return create_service_app("orchestrator", settings, description="Public REST API and the episode runner.")
