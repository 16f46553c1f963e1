"""The paper's rule-based baselines: random actions (RS) and greedy (fly to the landmark centroid, stop)."""

from __future__ import annotations

from services.orchestrator.agents.base import AGENTS, Agent
from services.orchestrator.control import path_to
from shared.schemas import Action, ParseRequest


@AGENTS.register("random")
class RandomAgent(Agent):
    """Uniform over the 13 actions (STOP included, so it stops at random), seeded by the episode seed."""

    ACTIONS = tuple(Action)

    async def next_action(self) -> Action:
        return self.ctx.rng.choice(self.ACTIONS)


@AGENTS.register("greedy")
class GreedyAgent(Agent):
    """Fly to the centroid of the instruction's anchoring landmark and stop there (start if none)."""

    def __init__(self, ctx: object) -> None:
        super().__init__(ctx)  # type: ignore[arg-type]
        self._queue: list[Action] = []
        self._target: tuple[float, float] | None = None

    async def begin(self) -> list[str]:
        ctx = self.ctx
        parsed = await ctx.backends.parse(
            ParseRequest(instruction=ctx.info.instruction, landmarks=[lm.name for lm in ctx.priors.landmarks])
        )
        name = parsed.primary_landmark or (parsed.landmarks[0] if parsed.landmarks else None)
        lm = ctx.landmark(name)
        self._target = (lm.center.x, lm.center.y) if lm else (ctx.pose.x, ctx.pose.y)
        ctx.emit("decision", {"stage": None, "reasoning": f"greedy: fly to the centroid of {name or 'the start'}"})
        return []

    async def next_action(self) -> Action:
        if not self._queue:
            assert self._target is not None
            p = self.ctx.pose
            self._queue = path_to(p.x, p.y, *self._target, limit=self.ctx.steps_left, bounds=self.ctx.bounds)
        return self._queue.pop(0) if self._queue else Action.STOP
