"""Runs one episode end to end against the services.

Per step: action → simulator (Zenoh query) → observation on Zenoh → perception → memory; the step
completes when memory acknowledges that step's detections, so results do not depend on how many
perception workers there are or how fast they are.
"""

from __future__ import annotations

import logging
import random
import time
from dataclasses import dataclass, field
from typing import Any

from services.orchestrator.agents import baselines, geonav  # noqa: F401  (registers the agents)
from services.orchestrator.agents.base import make_agent
from services.orchestrator.backends import Backends
from services.orchestrator.runner.context import Emit, EpisodeContext
from shared.errors import Conflict
from shared.geometry import Pose4D
from shared.schemas import (
    Ablation,
    EpisodeMetrics,
    EpisodeRequest,
    MemoryEpisodeInit,
    SimEpisodeCreate,
    SimEpisodeInfo,
    StepResult,
)
from shared.settings import OrchestratorSettings

log = logging.getLogger("geonav.orchestrator.runner")


def sim_spec(request: EpisodeRequest, episode_id: str | None, run_token: str | None = None) -> SimEpisodeCreate:
    """The simulator episode of a request: what the run creates (with its run token) and what
    submission checks (without one)."""
    return SimEpisodeCreate(
        episode_id=episode_id,
        dataset_episode=request.dataset_episode,
        custom=request.custom,
        altitude_m=request.altitude_m,
        max_steps=request.max_steps,
        seed=request.seed,
        publish_initial=False,  # step 0 is published once perception knows the episode's labels
        run_token=run_token,
    )


@dataclass
class RunTimings:
    """Where one episode's wall time went (seconds), for `geonav bench perf`."""

    step_rpc: list[float] = field(default_factory=list)
    step_wait: list[float] = field(default_factory=list)
    decide: list[float] = field(default_factory=list)
    total: float = 0.0
    republishes: int = 0


class EpisodeRunner:
    def __init__(
        self,
        episode_id: str,
        request: EpisodeRequest,
        backends: Backends,
        settings: OrchestratorSettings,
        emit: Emit,
        on_progress: Emit | None = None,
    ) -> None:
        self.episode_id = episode_id
        self.request = request
        self.backends = backends
        self.settings = settings
        self.emit = emit
        self.on_progress = on_progress
        self.timings = RunTimings()
        self.info: SimEpisodeInfo | None = None
        self.steps = 0

    async def run(self) -> EpisodeMetrics:
        """Run the episode; its metrics (a custom task without a target has none: use :meth:`run_task`)."""
        metrics = await self.run_task()
        if metrics is None:
            raise Conflict(f"episode {self.episode_id} is a custom task without a target: it has no metrics")
        return metrics

    @property
    def has_target(self) -> bool:
        custom = self.request.custom
        return custom is None or custom.target_position is not None

    async def run_task(self) -> EpisodeMetrics | None:
        """Run the episode; its metrics, or None for a custom task without a target (nothing to measure)."""
        started = time.perf_counter()
        b = self.backends
        await b.release(self.episode_id)  # a re-run after a crash starts from clean service state
        token = b.open_run(self.episode_id)
        ack0 = b.acks.expect(self.episode_id, 0)
        info = await b.create_episode(sim_spec(self.request, self.episode_id, token))
        self.info = info
        priors = self.request.priors or info.priors
        ctx = EpisodeContext(
            episode_id=self.episode_id,
            request=self.request,
            info=info,
            priors=priors,
            backends=b,
            settings=self.settings,
            emit=self.emit,
            pose=Pose4D(*info.start_pose),
            rng=random.Random(self.request.seed),
        )
        self.emit(
            "start",
            {
                "map": info.map_name,
                "instruction": info.instruction,
                "start_pose": list(info.start_pose),
                "difficulty": info.difficulty,
                "agent": self.request.agent.value,
            },
        )
        await b.init_memory(
            self.episode_id,
            MemoryEpisodeInit(
                priors=priors,
                hsg_enabled=Ablation.NO_HSG not in self.request.ablations,
                scm_enabled=Ablation.NO_SCM not in self.request.ablations,
                run_token=token,
            ),
        )
        agent = make_agent(self.request.agent, ctx)
        labels = await agent.begin()
        await b.configure_perception(self.episode_id, labels or ["car", "building", "parking lot", "road"])
        # Step 0 is published now, with memory and perception set up for this episode: its
        # detections use the episode's labels, whatever the parse took.
        await b.republish(self.episode_id)

        def on_hold(data: dict[str, Any]) -> None:
            """A step waits for memory (or resumes): the trace says so, at the last applied step."""
            self.emit("hold", {"step": ctx.step, **data})

        await b.wait_initial(self.episode_id, ack0, on_hold)
        while not ctx.done:
            t = time.perf_counter()
            action = await agent.next_action()
            self.timings.decide.append(time.perf_counter() - t)
            result, timing = await b.step(self.episode_id, ctx.step + 1, action, on_hold)
            self.timings.step_rpc.append(timing.rpc_s)
            self.timings.step_wait.append(timing.wait_s)
            self.timings.republishes += timing.republishes
            self._apply(ctx, action.value, result)
        # The simulator has no metrics for a task without a target (409): the run is still complete.
        metrics = await b.metrics(self.episode_id) if self.has_target else None
        self.timings.total = time.perf_counter() - started
        self.steps = ctx.step
        self.emit(
            "end",
            {"metrics": metrics.json_dict() if metrics else None, "steps": ctx.step, "usage": ctx.usage.as_dict()},
        )
        self.usage = ctx.usage
        return metrics

    def _apply(self, ctx: EpisodeContext, action: str, result: StepResult) -> None:
        ctx.step = result.step
        ctx.pose = Pose4D(*result.pose)
        ctx.done = result.done
        data = {
            "step": result.step,
            "action": action,
            "pose": [round(v, 3) for v in result.pose],
            "fenced": result.fenced,
            "stage": ctx.stage.value if ctx.stage else None,
            "distance_to_goal": result.evaluation.distance_to_goal,  # evaluator-only: display, never decisions
        }
        self.emit("step", data)
        if self.on_progress is not None:
            self.on_progress("step", {**data, "usage": ctx.usage.as_dict()})
