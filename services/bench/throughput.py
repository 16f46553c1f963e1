"""Episodes per minute through the REST API: 1, 2 and 4 perception workers, 1 vs 8 episodes in flight.

The same fixed set of GeoNav episodes (same ids, same seeds, so the same trajectories: results do not
depend on the number of workers) is run in every configuration; the client keeps ``concurrency``
episodes in flight (the orchestrator itself allows 8). CPU use is read from /proc for every process
of the stack over the window: ``cores`` = CPU seconds / wall seconds.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from services.bench import procstat
from services.bench.stackrun import pids, service_of
from services.cli.stack import StackLayout
from shared.clients.orchestrator import OrchestratorClient
from shared.schemas import EpisodeRequest, EpisodeState, EpisodeView

DONE = (EpisodeState.FINISHED, EpisodeState.FAILED, EpisodeState.CANCELLED)


@dataclass(frozen=True)
class Config:
    workers: int
    concurrency: int

    @property
    def name(self) -> str:
        return f"{self.workers} worker{'s' if self.workers > 1 else ''}, {self.concurrency} in parallel"


async def run_set(
    url: str, requests: Sequence[EpisodeRequest], concurrency: int, poll_s: float = 0.5
) -> list[EpisodeView]:
    """Run every request, ``concurrency`` at a time; the views of the finished episodes."""
    gate = asyncio.Semaphore(concurrency)
    client = OrchestratorClient(url, timeout=60.0)

    async def one(req: EpisodeRequest) -> EpisodeView:
        async with gate:
            accepted = await client.submit(req)
            while True:
                view = await client.episode(accepted.id)
                if view.status in DONE:
                    return view
                await asyncio.sleep(poll_s)

    try:
        return list(await asyncio.gather(*(one(r) for r in requests)))
    finally:
        await client.aclose()


def measure(layout: StackLayout, requests: Sequence[EpisodeRequest], config: Config) -> dict[str, Any]:
    procs = pids(layout)
    before = procstat.cpu_times(procs)
    t = time.monotonic()
    views = asyncio.run(run_set(layout.url("orchestrator"), requests, config.concurrency))
    wall = time.monotonic() - t
    cpu = procstat.cpu_delta(before, procstat.cpu_times(pids(layout)))
    by_service: dict[str, float] = {}
    for name, seconds in cpu.items():
        by_service[service_of(name)] = round(by_service.get(service_of(name), 0.0) + seconds, 2)
    finished = [v for v in views if v.status is EpisodeState.FINISHED and v.metrics is not None]
    steps = sum(v.metrics.steps for v in finished if v.metrics)
    total_cpu = sum(cpu.values())
    return {
        "config": config.name,
        "workers": config.workers,
        "concurrency": config.concurrency,
        "episodes": len(requests),
        "finished": len(finished),
        "steps": steps,
        "wall_s": round(wall, 2),
        "episodes_per_min": round(60.0 * len(finished) / wall, 2),
        "steps_per_s": round(steps / wall, 2),
        "cpu_s": round(total_cpu, 2),
        "cores": round(total_cpu / wall, 2),
        "cpu_s_by_service": dict(sorted(by_service.items())),
        "success": sum(bool(v.metrics and v.metrics.success) for v in finished),
    }


def speedup(
    results: Sequence[dict[str, Any]], *, key: str, base: dict[str, int], other: dict[str, int]
) -> float | None:
    """``key`` of the config matching ``other`` over the one matching ``base`` (same run)."""

    def find(match: dict[str, int]) -> dict[str, Any] | None:
        return next((r for r in results if all(r.get(k) == v for k, v in match.items())), None)

    a, b = find(base), find(other)
    if a is None or b is None or not a.get(key):
        return None
    return round(float(b[key]) / float(a[key]), 2)
