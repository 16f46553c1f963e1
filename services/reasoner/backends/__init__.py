"""Reasoner backends by name: ``offline`` (default) and ``llm``."""

from services.reasoner.backends import llm, offline  # noqa: F401 — registration
from services.reasoner.backends.base import BACKENDS, BackendDeps, ReasonerBackend

__all__ = ["BACKENDS", "BackendDeps", "ReasonerBackend"]
