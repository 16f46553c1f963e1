"""The service's runtime state: the simulator once the world is loaded, the publisher, metrics."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

from services.simulator.core import FRAME_URL, RunRefused, Simulator
from services.simulator.episode import SimEpisode
from shared.errors import Unavailable
from shared.schemas.actions import Action
from shared.schemas.episode import StepResult


class Publisher(Protocol):
    async def publish(self, ep: SimEpisode) -> None: ...


class SimMetrics:
    def __init__(self, registry: CollectorRegistry) -> None:
        self.steps = Counter("sim_steps_total", "Actions applied", ["via"], registry=registry)
        self.episodes = Counter("sim_episodes_created_total", "Episodes created", registry=registry)
        self.published = Counter("sim_observations_published_total", "Observations put on Zenoh", registry=registry)
        self.live = Gauge("sim_live_episodes", "Episodes not finished", registry=registry)
        self.refused = Counter(
            "sim_calls_refused_total",
            "Step and republish calls refused for their run token",
            ["reason"],
            registry=registry,
        )
        self.step_seconds = Histogram(
            "sim_step_seconds",
            "Step + render + publish time",
            ["via"],
            registry=registry,
            buckets=(0.0005, 0.001, 0.002, 0.005, 0.01, 0.025, 0.05, 0.1),
        )


@dataclass
class SimState:
    """What the lifespan built: the simulator (once the world is loaded) and the publisher."""

    metrics: SimMetrics
    simulator: Simulator | None = None
    error: str | None = None
    started: float = field(default_factory=time.monotonic)
    publisher: Publisher | None = None

    def require(self) -> Simulator:
        if self.simulator is not None:
            return self.simulator
        if self.error is not None:
            raise Unavailable(f"the world could not be loaded: {self.error}")
        raise Unavailable(f"the world is still loading ({time.monotonic() - self.started:.0f} s)")

    def readiness(self) -> str | None:
        if self.simulator is not None:
            return None
        return f"failed: {self.error}" if self.error else "loading"

    async def publish(self, ep: SimEpisode) -> None:
        if self.publisher is not None:
            await self.publisher.publish(ep)
            self.metrics.published.inc()

    async def step(
        self,
        episode_id: str,
        action: Action | str,
        via: str,
        expect_step: int | None = None,
        run_token: str | None = None,
    ) -> StepResult:
        """Apply, publish, count (a call refused for its run token is counted by reason)."""
        t0 = time.perf_counter()
        sim = self.require()
        try:
            result = sim.step(episode_id, action, expect_step, run_token)
        except RunRefused as exc:
            self.metrics.refused.labels(exc.reason).inc()
            raise
        ep = sim.get(episode_id)
        await self.publish(ep)
        self.metrics.steps.labels(via).inc()
        self.metrics.step_seconds.labels(via).observe(time.perf_counter() - t0)
        if result.done:
            self.metrics.live.set(sim.live())
        return result

    async def republish(self, episode_id: str, run_token: str | None = None) -> StepResult:
        """Publish the episode's current observation again (a lost frame), if the call carries its token."""
        try:
            ep = self.require().authorize(episode_id, run_token, "a republish")
        except RunRefused as exc:
            self.metrics.refused.labels(exc.reason).inc()
            raise
        if ep.seq:  # a first publication (``publish_initial`` false) is no repeat
            ep.attempt += 1
        await self.publish(ep)
        return ep.result(FRAME_URL.format(id=ep.id))
