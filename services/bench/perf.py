"""``geonav bench perf``: the stack's speed, each figure with median and p99, ratios from the same run.

On one stack (router, five services, perception workers as processes):

1. resident memory of every process, idle;
2. the per-step latency breakdown (:mod:`services.bench.latency`), one episode at a time, with each
   service's event-loop lag over it (:mod:`services.bench.loopstats`);
3. episodes per minute (:mod:`services.bench.throughput`) with 2 workers at 8 and 1 episode(s) in
   flight, then 1 and 4 workers at 8 — the worker count changed with ``geonav scale``; resident
   memory is sampled all along (under load), the loop lag read per configuration;

then, without the stack: the in-process floor on the same steps (:mod:`services.bench.floor`), the
512×512 frame over Zenoh vs HTTP (:mod:`services.bench.transport`) and the HSG sweep at 1k, 10k and
100k nodes (:mod:`services.bench.hsg_scaling`).
"""

from __future__ import annotations

import asyncio
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from pydantic import SecretStr

from services.bench import floor, hsg_scaling, latency, loopstats, machine, probe, procstat, throughput, transport
from services.bench.budget import DIFFICULTIES
from services.bench.navreport import episode_order
from services.bench.stackrun import StackOptions, describe, pids, running, scale_workers
from services.cli.stack import StackLayout
from services.cli.stack_secrets import StackSecrets
from shared.clients.orchestrator import OrchestratorClient
from shared.schemas import AgentKind, EpisodeRequest


@dataclass(frozen=True)
class PerfSettings:
    latency_episodes: int = 3
    latency_max_steps: int = 200
    throughput_episodes: int = 8  # 8 so that "8 in flight" is 8
    throughput_max_steps: int = 40  # capped episodes: the sweep costs 4 configurations, not 4 reports
    configs: tuple[tuple[int, int], ...] = ((2, 8), (2, 1), (1, 8), (4, 8))  # (workers, in flight)
    transport_n: int = 300
    hsg_sizes: tuple[int, ...] = (1_000, 10_000, 100_000)
    floor_max_steps: int | None = None
    split: str = "test_unseen"
    sample_seed: int = 1


FULL = PerfSettings()
QUICK = PerfSettings(
    latency_episodes=1,
    latency_max_steps=30,
    throughput_episodes=3,
    throughput_max_steps=20,
    configs=((2, 3), (1, 3)),  # one scale-down is enough to check `geonav scale` and the speed-up
    transport_n=30,
    hsg_sizes=(1_000,),
    floor_max_steps=30,
)


def pick(order: dict[tuple[str, str], list[str]], split: str, n: int, skip: int = 0) -> list[str]:
    """``n`` episodes of ``split``, difficulties in turn, after the first ``skip`` of each round."""
    lists = [order.get((split, d), []) for d in DIFFICULTIES]
    out: list[str] = []
    i = skip
    while len(out) < n and any(i < len(lst) for lst in lists):
        for lst in lists:
            if i < len(lst) and len(out) < n:
                out.append(lst[i])
        i += 1
    return out


async def _order(url: str, seed: int) -> dict[tuple[str, str], list[str]]:
    client = OrchestratorClient(url, timeout=30.0)
    try:
        order, _ = await episode_order(client, seed)
        return order
    finally:
        await client.aclose()


def _requests(ids: Sequence[str], max_steps: int, seed: int = 0) -> list[EpisodeRequest]:
    return [EpisodeRequest(dataset_episode=e, agent=AgentKind.GEONAV, seed=seed, max_steps=max_steps) for e in ids]


def _latency(layout: StackLayout, ids: Sequence[str], s: PerfSettings) -> tuple[dict[str, Any], list[floor.Replay]]:
    secrets = StackSecrets.load(layout.run_dir)  # the driver logs in as the orchestrator, the probe as bench
    settings = latency.orchestrator_settings({n: layout.url(n) for n in layout.ports}, layout.endpoint)
    user, password = secrets.login("orchestrator")
    bus = settings.bus.model_copy(update={"user": user, "password": SecretStr(password)})
    settings = settings.model_copy(update={"bus": bus, "stack_token": SecretStr(secrets.stack_token)})
    requests = [(f"bench-lat-{i}-{int(time.time())}", r) for i, r in enumerate(_requests(ids, s.latency_max_steps))]
    probe_env = secrets.env_for("bench", layout.run_dir)
    with probe.running(layout.endpoint, latency.probe_path(layout.run_dir), env=probe_env) as records:
        lag_before = loopstats.scrape(layout.url)
        driven, backends = asyncio.run(latency.drive(settings, requests, parallel=1))
        lag = loopstats.over(lag_before, loopstats.scrape(layout.url))
    parts = latency.breakdown(driven, backends.stamps, records)
    replays = [
        floor.Replay(
            d.request.dataset_episode or "",
            d.request.seed,
            d.request.altitude_m,
            backends.labels.get(d.episode_id, []),
            d.actions,
        )
        for d in driven
        if d.error is None
    ]
    result = {
        "components": parts.summary(),
        "calls": latency.calls_summary(backends),
        "episodes": len(driven),
        "errors": [d.error for d in driven if d.error],
        "steps": sum(d.steps for d in driven),
        "workers": len(layout.workers),
        "in_flight": 1,
        "loop_lag": lag,
    }
    return result, replays


def _throughput(layout: StackLayout, ids: Sequence[str], s: PerfSettings) -> list[dict[str, Any]]:
    requests = _requests(ids, s.throughput_max_steps, seed=0)
    out = []
    for workers, concurrency in s.configs:
        if workers != len(layout.workers):
            scale_workers(layout, workers)
        cfg = throughput.Config(workers, concurrency)
        print(f"bench perf: throughput, {cfg.name} …", file=sys.stderr, flush=True)
        before = loopstats.scrape(layout.url)
        out.append(throughput.measure(layout, requests, cfg) | {"loop_lag": {}})
        out[-1]["loop_lag"] = loopstats.over(before, loopstats.scrape(layout.url))
    return out


def run(world: Path, opts: StackOptions, *, quick: bool = False) -> dict[str, Any]:
    s = QUICK if quick else FULL
    phases: dict[str, float] = {}
    out: dict[str, Any] = {"settings": asdict(s), "machine": machine.describe()}
    t = time.monotonic()
    with running(world, opts) as layout:
        out["stack"] = describe(layout)
        time.sleep(2.0)
        idle = procstat.snapshot_rss(pids(layout))
        order = asyncio.run(_order(layout.url("orchestrator"), s.sample_seed))
        warm = pick(order, s.split, 1, skip=50)
        asyncio.run(throughput.run_set(layout.url("orchestrator"), _requests(warm, 20), 1))  # warm the caches
        sampler = procstat.RssSampler(lambda: pids(layout)).start()
        try:
            print(
                f"bench perf: per-step latency breakdown … ({time.monotonic() - t:.0f} s in)",
                file=sys.stderr,
                flush=True,
            )
            t1 = time.monotonic()
            out["latency"], replays = _latency(layout, pick(order, s.split, s.latency_episodes), s)
            phases["latency"] = time.monotonic() - t1
            t1 = time.monotonic()
            out["throughput"] = _throughput(layout, pick(order, s.split, s.throughput_episodes, skip=5), s)
            phases["throughput"] = time.monotonic() - t1
        finally:
            load = sampler.stop()
        out["rss"] = {"idle": idle, "load": load}
    phases["stack"] = time.monotonic() - t
    print(f"bench perf: in-process floor … ({time.monotonic() - t:.0f} s in)", file=sys.stderr, flush=True)
    t1 = time.monotonic()
    out["floor"] = floor.run(world, replays, s.floor_max_steps)
    phases["floor"] = time.monotonic() - t1
    full = out["latency"]["components"].get("critical_path", {}).get("median_ms")
    base = out["floor"].get("step", {}).get("median_ms")
    out["floor_ratio"] = round(full / base, 2) if full and base else None
    print(f"bench perf: frame transport … ({time.monotonic() - t:.0f} s in)", file=sys.stderr, flush=True)
    t1 = time.monotonic()
    out["transport"] = transport.run(s.transport_n)
    phases["transport"] = time.monotonic() - t1
    print(f"bench perf: HSG scaling … ({time.monotonic() - t:.0f} s in)", file=sys.stderr, flush=True)
    t1 = time.monotonic()
    out["hsg"] = hsg_scaling.run(s.hsg_sizes, quick=quick)
    phases["hsg"] = time.monotonic() - t1
    tp = out["throughput"]
    out["speedups"] = {
        "workers_1_to_2": throughput.speedup(
            tp, key="episodes_per_min", base={"workers": 1}, other={"workers": 2, "concurrency": _most(s)}
        ),
        "workers_1_to_4": throughput.speedup(tp, key="episodes_per_min", base={"workers": 1}, other={"workers": 4}),
        "in_flight_1_to_n": throughput.speedup(
            tp,
            key="episodes_per_min",
            base={"workers": 2, "concurrency": 1},
            other={"workers": 2, "concurrency": _most(s)},
        ),
    }
    phases["total"] = time.monotonic() - t
    out["phases_s"] = {k: round(v, 1) for k, v in phases.items()}
    return out


def _most(s: PerfSettings) -> int:
    return max(c for _, c in s.configs)
