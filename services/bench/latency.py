"""Per-step latency breakdown: episodes driven in-process by the orchestrator's own runner.

The runner (:class:`EpisodeRunner`) and its :class:`Backends` are the orchestrator's code, used here
as a library against a running stack (simulator, perception, memory, reasoner as processes behind a
router); :class:`TimedBackends` adds wall-clock stamps around each step and each reasoner/memory
call. A bus probe process (:mod:`services.bench.probe`) timestamps the observation, the detection
batch and the applied ack of every step. Per step, on one host clock (``time.time_ns``):

- ``sim``: step request sent → observation stamped by the simulator (request hop, step, render, encode);
- ``transport``: observation stamped → detections published by the dispatcher, minus the worker's
  own time: the frame's hops (simulator → router → dispatcher → router → worker), queueing, the reply;
- ``perception``: the worker's queue + detect time (``DetectionBatch.latency_ms``);
- ``memory``: detections published → ack received by the probe (the batch's hop, its SQLite log
  append, the ack; the SCM + HSG apply follows the ack, and a read of the episode waits for it);
- ``decision``: the agent's ``next_action`` (reasoner and memory calls on the steps that make them);
- ``orchestration``: ack received by the probe → the runner's step call returned (the ack's delivery
  to the runner and its wake-up);
- beside them, ``frame_hop``: observation stamped → received by the probe (one frame through the
  router, measured alone).

The six components add up to the step's wall time (``step_total``) step by step.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from services.bench.probe import Record
from services.bench.stats import summary_ms
from services.orchestrator.backends import Backends, StepTiming
from services.orchestrator.runner.episode import EpisodeRunner, RunTimings
from services.orchestrator.waiting import OnHold
from shared.bus import Bus
from shared.schemas import (
    Action,
    Decision,
    DecisionRequest,
    EpisodeRequest,
    OpChainReply,
    OpChainRequest,
    ParsedInstruction,
    ParseRequest,
    Plan,
    PlanRequest,
    QueryRequest,
    QueryResult,
    ScmLayers,
    StepResult,
)
from shared.settings import BusSettings, OrchestratorSettings

T = TypeVar("T")

#: The components of a step's wall time; they add up to ``step_total`` step by step.
COMPONENTS = ("sim", "transport", "perception", "memory", "decision", "orchestration")
#: Measured beside them: one frame hop alone, and the step without the decision.
EXTRA = ("frame_hop", "critical_path", "step_total")


@dataclass(frozen=True)
class StepStamp:
    send_ns: int
    reply_ns: int
    ack_ns: int


class TimedBackends(Backends):
    """The orchestrator's backends with wall-clock stamps around steps and reasoner/memory calls."""

    def __init__(self, settings: OrchestratorSettings, bus: Bus) -> None:
        super().__init__(settings, bus)
        self.stamps: dict[tuple[str, int], StepStamp] = {}
        self.calls: dict[str, list[float]] = {}
        self.labels: dict[str, list[str]] = {}

    async def step(
        self, episode_id: str, step: int, action: Action, on_hold: OnHold | None = None
    ) -> tuple[StepResult, StepTiming]:
        send = time.time_ns()
        result, timing = await super().step(episode_id, step, action, on_hold)
        self.stamps[(episode_id, step)] = StepStamp(send, send + int(timing.rpc_s * 1e9), time.time_ns())
        return result, timing

    async def configure_perception(self, episode_id: str, labels: list[str]) -> None:
        self.labels[episode_id] = list(labels)
        await super().configure_perception(episode_id, labels)

    async def _timed(self, name: str, call: Awaitable[T]) -> T:
        t = time.perf_counter()
        try:
            return await call
        finally:
            self.calls.setdefault(name, []).append(time.perf_counter() - t)

    async def parse(self, req: ParseRequest) -> ParsedInstruction:
        return await self._timed("reasoner parse", super().parse(req))

    async def plan(self, req: PlanRequest) -> Plan:
        return await self._timed("reasoner plan", super().plan(req))

    async def decide(self, req: DecisionRequest, timeout: float) -> Decision:
        return await self._timed("reasoner decide", super().decide(req, timeout))

    async def opchain(self, req: OpChainRequest) -> OpChainReply:
        return await self._timed("reasoner opchain", super().opchain(req))

    async def query(self, episode_id: str, request: QueryRequest, *, trace: bool = False) -> QueryResult:
        return await self._timed("memory query", super().query(episode_id, request, trace=trace))

    async def scm_layers(self, episode_id: str) -> ScmLayers:
        return await self._timed("memory scm layers", super().scm_layers(episode_id))

    async def scm_png(self, episode_id: str, size: int = 1024) -> bytes:
        return await self._timed("memory scm png", super().scm_png(episode_id, size))


@dataclass
class Driven:
    """One in-process episode: what it asked, its per-step actions, its runner's timings."""

    episode_id: str
    request: EpisodeRequest
    actions: list[str] = field(default_factory=list)
    timings: RunTimings = field(default_factory=RunTimings)
    steps: int = 0
    success: bool = False
    error: str | None = None


def orchestrator_settings(urls: dict[str, str], endpoint: str) -> OrchestratorSettings:
    return OrchestratorSettings(
        simulator_url=urls["simulator"],
        perception_url=urls["perception"],
        memory_url=urls["memory"],
        reasoner_url=urls["reasoner"],
        bus=BusSettings(endpoint=endpoint),
    )


async def drive(
    settings: OrchestratorSettings, requests: Sequence[tuple[str, EpisodeRequest]], parallel: int = 1
) -> tuple[list[Driven], TimedBackends]:
    """Run the episodes with the orchestrator's runner, ``parallel`` at a time."""
    bus = await Bus.open(settings.bus, "bench-driver")
    backends = TimedBackends(settings, bus)
    await backends.start()
    gate = asyncio.Semaphore(parallel)
    driven = [Driven(eid, req) for eid, req in requests]

    async def one(d: Driven) -> None:
        def emit(kind: str, data: dict[str, Any]) -> None:
            if kind == "step":
                d.actions.append(str(data["action"]))

        async with gate:
            runner = EpisodeRunner(d.episode_id, d.request, backends, settings, emit)
            try:
                metrics = await runner.run()
                d.steps, d.success = metrics.steps, metrics.success
            except Exception as exc:  # one failed episode is reported, the others still count
                d.error = f"{type(exc).__name__}: {exc}"
            finally:
                d.timings = runner.timings
                await backends.release(d.episode_id)

    try:
        await asyncio.gather(*(one(d) for d in driven))
    finally:
        await backends.close()
        await bus.close()
    return driven, backends


def first_records(records: Sequence[Record]) -> dict[tuple[str, str, int], Record]:
    """The earliest record of each (kind, episode, step): a republished frame counts from its first copy."""
    out: dict[tuple[str, str, int], Record] = {}
    for r in records:
        key = (r.kind, r.episode_id, r.step)
        if key not in out or r.recv_ns < out[key].recv_ns:
            out[key] = r
    return out


@dataclass
class Breakdown:
    """Seconds per component, one value per step; ``missing`` steps lacked a message and are left out."""

    parts: dict[str, list[float]] = field(default_factory=lambda: {c: [] for c in (*COMPONENTS, *EXTRA)})
    missing: int = 0

    def summary(self) -> dict[str, Any]:
        return {k: summary_ms(v) for k, v in self.parts.items()} | {"steps_without_all_messages": self.missing}


def breakdown(
    driven: Sequence[Driven], stamps: dict[tuple[str, int], StepStamp], records: Sequence[Record]
) -> Breakdown:
    """Each step's components from the runner's stamps and the probe's records."""
    first = first_records(records)
    out = Breakdown()
    for d in driven:
        decide = d.timings.decide
        for i, seconds in enumerate(decide):
            step = i + 1
            stamp = stamps.get((d.episode_id, step))
            obs = first.get(("obs", d.episode_id, step))
            det = first.get(("det", d.episode_id, step))
            ack = first.get(("ack", d.episode_id, step))
            if stamp is None or obs is None or det is None or ack is None:
                out.missing += 1
                continue
            perception = det.latency_ms / 1e3
            parts = {
                "sim": (obs.stamp_ns - stamp.send_ns) / 1e9,
                "transport": (det.stamp_ns - obs.stamp_ns) / 1e9 - perception,
                "perception": perception,
                "memory": (ack.recv_ns - det.stamp_ns) / 1e9,
                "decision": seconds,
                "orchestration": (stamp.ack_ns - ack.recv_ns) / 1e9,
                "frame_hop": (obs.recv_ns - obs.stamp_ns) / 1e9,
                "critical_path": (stamp.ack_ns - stamp.send_ns) / 1e9,
                "step_total": seconds + (stamp.ack_ns - stamp.send_ns) / 1e9,
            }
            for k, v in parts.items():
                out.parts[k].append(v)
    return out


def calls_summary(backends: TimedBackends) -> dict[str, Any]:
    return {name: summary_ms(v) for name, v in sorted(backends.calls.items())}


def probe_path(run_dir: Path) -> Path:
    run_dir.mkdir(parents=True, exist_ok=True)
    return run_dir / "probe.json"
