"""Offline stage policies, registered by stage name in :data:`POLICIES`."""

from services.reasoner.policies import localize, navigate, search  # noqa: F401 — registration
from services.reasoner.policies.base import POLICIES, PolicyContext, StagePolicy

__all__ = ["POLICIES", "PolicyContext", "StagePolicy"]
