"""Reasoner backends by name: ``offline`` (default), ``llm`` and ``hf``."""

from services.reasoner.backends import hf, llm, offline  # noqa: F401 — registration
from services.reasoner.backends.base import BACKENDS, BackendDeps, ReasonerBackend

__all__ = ["BACKENDS", "BackendDeps", "ReasonerBackend"]
