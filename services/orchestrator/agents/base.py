"""Agents: what chooses the next action of an episode. Registered by ``AgentKind``."""

from __future__ import annotations

from abc import ABC, abstractmethod

from services.orchestrator.runner.context import EpisodeContext
from shared.registry import Registry
from shared.schemas import Action, AgentKind


class Agent(ABC):
    """One instance per episode run."""

    def __init__(self, ctx: EpisodeContext) -> None:
        self.ctx = ctx

    async def begin(self) -> list[str]:
        """Prepare (parse, plan); returns the perception labels for this episode."""
        return []

    @abstractmethod
    async def next_action(self) -> Action:
        """The next primitive action (called once per step until the episode is done)."""


AGENTS: Registry[Agent] = Registry("agent", Agent)


def make_agent(kind: AgentKind, ctx: EpisodeContext) -> Agent:
    return AGENTS.get(kind.value)(ctx)
