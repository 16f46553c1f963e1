"""Reasoner service app factory."""

from __future__ import annotations

from fastapi import FastAPI

from shared.service import create_service_app
from shared.settings import ReasonerSettings


def create_app(settings: ReasonerSettings | None = None) -> FastAPI:
    settings = settings or ReasonerSettings()
    return create_service_app("reasoner", settings, description="Parser, stage scheduler, policies, LLM backends.")
