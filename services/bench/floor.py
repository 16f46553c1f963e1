"""The in-process floor: the same steps done in one process, without any transport.

For each episode the latency benchmark drove through the stack, the same actions are replayed here
on the simulator, the classical detector (with the labels the episode configured) and the memory's
episode state, all as libraries: render → detect → SCM + HSG update, step after step. What the stack
adds on top of this — serialisation, Zenoh and HTTP hops, queueing, the SQLite commit, the service
loops — is the difference. The decision is left out of both sides of the ratio (it is the same code).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from services.bench.stats import summary_ms

DEFAULT_LABELS = ["car", "building", "parking lot", "road"]


@dataclass(frozen=True)
class Replay:
    """One episode to replay: its dataset episode, seed, start altitude, labels and actions."""

    dataset_episode: str
    seed: int
    altitude_m: float | None
    labels: list[str]
    actions: list[str]


def run(world: Path, replays: Sequence[Replay], max_steps: int | None = None) -> dict[str, Any]:
    """Per-step seconds of render, detect, memory apply and their sum (median, p99)."""
    import cv2

    from services.memory.episode import EpisodeMemory
    from services.perception.detector import create_detector
    from services.perception.jobs import batch_for
    from services.simulator.core import Simulator
    from services.simulator.datasets.citynav import CityNavDataset
    from shared.schemas import MemoryEpisodeInit, SimEpisodeCreate
    from shared.schemas.observation import FrameEncoding
    from shared.settings import PerceptionWorkerSettings, SimulatorSettings
    from shared.settings.memory import MemorySettings

    cv2.setNumThreads(1)  # a worker process is one core, like here
    sim = Simulator(CityNavDataset(world), frame_noise_sigma=SimulatorSettings().frame_noise_sigma)
    detector = create_detector(PerceptionWorkerSettings())
    detector.warmup()
    parts: dict[str, list[float]] = {"render": [], "detect": [], "memory": [], "step": []}
    done = 0
    for i, r in enumerate(replays):
        ep = sim.create(
            SimEpisodeCreate(
                episode_id=f"floor-{i}", dataset_episode=r.dataset_episode, seed=r.seed, altitude_m=r.altitude_m
            )
        )
        mem = EpisodeMemory(ep.id, MemoryEpisodeInit(priors=sim.priors(ep.world.name)), MemorySettings())
        labels = r.labels or DEFAULT_LABELS
        _apply(ep, mem, detector, labels, batch_for)  # step 0, as the stack does at creation
        for action in r.actions:
            if ep.done or (max_steps is not None and done >= max_steps):
                break
            t0 = time.perf_counter()
            sim.step(ep.id, action)
            ep.frame()
            t1 = time.perf_counter()
            header = ep.header(FrameEncoding.RAW)
            dets = detector.detect([ep.frame()], [header], labels)[0]
            t2 = time.perf_counter()
            batch = batch_for(header, backend="classical")
            batch.detections = dets
            mem.apply(batch)
            t3 = time.perf_counter()
            parts["render"].append(t1 - t0)
            parts["detect"].append(t2 - t1)
            parts["memory"].append(t3 - t2)
            parts["step"].append(t3 - t0)
            done += 1
    return {k: summary_ms(v) for k, v in parts.items()} | {"steps": done}


def _apply(ep: Any, mem: Any, detector: Any, labels: list[str], batch_for: Any) -> None:
    from shared.schemas.observation import FrameEncoding

    header = ep.header(FrameEncoding.RAW)
    batch = batch_for(header, backend="classical")
    batch.detections = detector.detect([ep.frame()], [header], labels)[0]
    mem.apply(batch)
