"""The bounded load test: N episodes submitted at once through the public REST API.

While they run, ``readers`` concurrent clients read episode status (``GET /v1/episodes/{id}``) in a
loop, and a sampler records every process's resident memory. The result: whether every episode
finished, the status-read latency under that load (median, p95, p99, max), the submit latency, the
peak RSS per process and every ERROR line (or traceback) any process logged.

``geonav bench load`` runs the full version on a stack of its own (50 episodes, 2 perception
workers); ``tests/e2e/test_load_quick.py`` runs a short one on the e2e stack and asserts completion
and clean logs. Latency is measured here, never asserted by tests.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import statistics
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from services.bench.procstat import RssSampler
from services.bench.stats import pct
from shared.clients.orchestrator import OrchestratorClient
from shared.errors import ConfigError, GeoNavError, TooManyRequests
from shared.schemas import EpisodeRequest, EpisodeState, EpisodeView

DONE = (EpisodeState.FINISHED, EpisodeState.FAILED, EpisodeState.CANCELLED)
DIFFICULTIES = ("easy", "medium", "hard")
#: A log line at ERROR or CRITICAL level (shared.logs' format: "<date> <time> LEVEL service ...").
ERROR_LINE = re.compile(r"^\S+ \S+ (ERROR|CRITICAL) ")
STATUS_TARGET_P99_MS = 100.0


@dataclass(frozen=True)
class LoadPlan:
    episodes: int = 50
    max_steps: int = 60
    readers: int = 4  # concurrent status readers
    read_pause_s: float = 0.02  # each reader's pause between two reads
    split: str = "test_unseen"
    difficulties: tuple[str, ...] = DIFFICULTIES
    timeout_s: float = 3600.0

    def __post_init__(self) -> None:
        if not 1 <= self.episodes <= 10_000:
            raise ConfigError("episodes must be between 1 and 10000")
        if not 1 <= self.max_steps <= 200:
            raise ConfigError("max steps must be between 1 and 200")
        if not 1 <= self.readers <= 256:
            raise ConfigError("readers must be between 1 and 256")


@dataclass
class Reads:
    latencies_s: list[float] = field(default_factory=list)
    errors: int = 0


def log_errors(run_dir: Path, allow: Callable[[str, str], bool] | None = None) -> dict[str, list[str]]:
    """ERROR/CRITICAL lines and tracebacks per process log of a run directory (``allow`` exempts)."""
    out: dict[str, list[str]] = {}
    for path in sorted(run_dir.glob("*.log")):
        bad = [
            line
            for line in path.read_text(errors="replace").splitlines()
            if (ERROR_LINE.match(line) or line.startswith("Traceback"))
            and not (allow is not None and allow(path.stem, line))
        ]
        if bad:
            out[path.stem] = bad
    return out


def status_histogram(text: str) -> dict[float, float]:
    """The orchestrator's server-side latency histogram of status reads: upper bound (s) -> count."""
    from prometheus_client.parser import text_string_to_metric_families

    out: dict[float, float] = {}
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            if (
                sample.name == "http_request_duration_seconds_bucket"
                and sample.labels.get("method") == "GET"
                and sample.labels.get("route") == "/v1/episodes/{episode_id}"
            ):
                out[float(sample.labels["le"])] = float(sample.value)
    return out


def histogram_quantile_ms(before: dict[float, float], after: dict[float, float], q: float) -> float | None:
    """The bucket bound under which a fraction ``q`` of the reads between two scrapes finished (ms)."""
    delta = {le: after.get(le, 0.0) - before.get(le, 0.0) for le in after}
    total = delta.get(float("inf"), 0.0)
    if total <= 0:
        return None
    for le in sorted(delta):
        if delta[le] >= q * total:
            return round(le * 1000, 1) if le != float("inf") else None
    return None


def latency_summary(values_s: list[float]) -> dict[str, float]:
    if not values_s:
        return {"n": 0}
    return {
        "n": len(values_s),
        "median_ms": round(statistics.median(values_s) * 1000, 2),
        "p95_ms": round(pct(values_s, 95) * 1000, 2),
        "p99_ms": round(pct(values_s, 99) * 1000, 2),
        "max_ms": round(max(values_s) * 1000, 2),
    }


async def pick_requests(client: OrchestratorClient, plan: LoadPlan) -> list[EpisodeRequest]:
    """``plan.episodes`` requests over the split's episodes (every difficulty), cycling with new seeds."""
    maps = await client.maps()
    ids: list[str] = []
    for m in maps.get("maps", []):
        for d in plan.difficulties:
            listing = await client.map_episodes(m["name"], split=plan.split, difficulty=d)
            ids += [e["id"] for e in listing.get("items", [])]
    if not ids:
        raise ConfigError(f"the stack serves no {plan.split} episodes")
    ids.sort()
    return [
        EpisodeRequest(dataset_episode=ids[i % len(ids)], seed=i // len(ids), max_steps=plan.max_steps)
        for i in range(plan.episodes)
    ]


async def _submit(client: OrchestratorClient, request: EpisodeRequest, key: str) -> tuple[str, float]:
    started = time.perf_counter()
    while True:
        try:
            accepted = await client.submit(request, idempotency_key=key)
            return accepted.id, time.perf_counter() - started
        except TooManyRequests as exc:  # the API's backpressure: wait as told
            await asyncio.sleep(min(exc.retry_after, 5.0))


async def _reader(
    client: OrchestratorClient, ids: list[str], views: dict[str, EpisodeView], reads: Reads, plan: LoadPlan, k: int
) -> None:
    i = k
    while any(views[e].status not in DONE for e in ids):
        eid = ids[i % len(ids)]
        i += 1
        if views[eid].status in DONE:
            continue
        started = time.perf_counter()
        try:
            views[eid] = await client.episode(eid)
            reads.latencies_s.append(time.perf_counter() - started)
        except GeoNavError:
            reads.errors += 1
        await asyncio.sleep(plan.read_pause_s)


async def run_load(
    url: str,
    plan: LoadPlan,
    *,
    pids: Callable[[], Mapping[str, int]],
    run_dir: Path | None = None,
    token: str | None = None,
    requests: list[EpisodeRequest] | None = None,
) -> dict[str, Any]:
    """Submit every episode at once, read status under load until all are done, report."""
    sampler = RssSampler(pids, period_s=0.5).start()
    reads = Reads()
    load_before = os.getloadavg()
    started = time.monotonic()
    client = OrchestratorClient(url, timeout=60.0, token=token)
    try:
        hist_before = status_histogram((await client.request("GET", "/metrics")).text)
        todo = requests if requests is not None else await pick_requests(client, plan)
        stamp = time.time_ns()
        submitted = await asyncio.gather(*(_submit(client, r, f"load-{stamp}-{i}") for i, r in enumerate(todo)))
        ids = [eid for eid, _ in submitted]
        submitted_s = time.monotonic() - started
        views = {eid: await client.episode(eid) for eid in ids}
        readers = [
            asyncio.create_task(_reader(client, ids, views, reads, plan, k * max(1, len(ids) // plan.readers)))
            for k in range(plan.readers)
        ]
        try:
            await asyncio.wait_for(asyncio.gather(*readers), plan.timeout_s)
        except TimeoutError:
            left = sum(v.status not in DONE for v in views.values())
            raise TimeoutError(f"{left} episode(s) not done after {plan.timeout_s:.0f}s") from None
        final = [await client.episode(eid) for eid in ids]
        hist_after = status_histogram((await client.request("GET", "/metrics")).text)
    finally:
        await client.aclose()
        rss = sampler.stop()
    wall = time.monotonic() - started
    finished = [v for v in final if v.status is EpisodeState.FINISHED]
    failed = {v.id: f"{v.status.value}: {v.error}" for v in final if v.status is not EpisodeState.FINISHED}
    errors = log_errors(run_dir) if run_dir is not None else {}
    status = latency_summary(reads.latencies_s)
    return {
        "plan": asdict(plan),
        "episodes": len(final),
        "finished": len(finished),
        "failed": failed,
        "steps": sum(v.metrics.steps for v in finished if v.metrics),
        "wall_s": round(wall, 1),
        "submit_all_s": round(submitted_s, 2),
        "submit": latency_summary([s for _, s in submitted]),
        "episodes_per_min": round(60 * len(finished) / wall, 2) if wall > 0 else 0.0,
        "status_reads": status,
        "status_read_errors": reads.errors,
        # where a read's time went: inside the orchestrator (histogram bucket bounds) vs on the wire/CPU queue
        "status_server_p50_ms_le": histogram_quantile_ms(hist_before, hist_after, 0.50),
        "status_server_p99_ms_le": histogram_quantile_ms(hist_before, hist_after, 0.99),
        "load_average": {"start": [round(v, 2) for v in load_before], "end": [round(v, 2) for v in os.getloadavg()]},
        "cpus": os.cpu_count(),
        "status_p99_target_ms": STATUS_TARGET_P99_MS,
        "status_p99_met": bool(status.get("p99_ms", 1e9) <= STATUS_TARGET_P99_MS),
        "rss_peak_mib": {name: v["peak_mib"] for name, v in rss.items()},
        "log_errors": {name: len(lines) for name, lines in errors.items()},
        "log_error_samples": {name: lines[:5] for name, lines in errors.items()},
    }


# --- `geonav bench load`: the full version on a stack of its own ------------------------------


def world_for(seed: int, blocks: int) -> Path:
    """The synthetic world of the benchmarks (generated once under .geonav/bench/worlds)."""
    path = Path(".geonav/bench/worlds") / f"seed{seed}-b{blocks}"
    if not (path / "cityrefer").is_dir():
        from services.simulator.datasets.writer import write_dataset
        from services.simulator.synth.generate import SyntheticDataset

        path.parent.mkdir(parents=True, exist_ok=True)
        write_dataset(SyntheticDataset(seed=seed, blocks=blocks), path)
    return path


def cli_main(args: argparse.Namespace) -> int:
    from services.bench.stackrun import StackOptions, pids, running

    if args.quick:
        args.episodes, args.max_steps = 12, 15
    plan = LoadPlan(episodes=args.episodes, max_steps=args.max_steps, readers=args.readers)
    if not 1 <= args.blocks <= 64:
        raise ConfigError("--blocks must be between 1 and 64")
    if not 1 <= args.perception_workers <= 64:
        raise ConfigError("--perception-workers must be between 1 and 64")
    world = world_for(args.seed, args.blocks)
    opts = StackOptions(
        run_dir=args.run_dir,
        data_dir=args.data_dir / time.strftime("%Y%m%d-%H%M%S"),
        workers=args.perception_workers,
        parallel=args.parallel,
        base_port=args.base_port,
        endpoint=args.endpoint,
        timeout=args.timeout,
        env=tuple(args.env),
    )
    with running(world, opts) as layout:
        result = asyncio.run(
            run_load(layout.url("orchestrator"), plan, pids=lambda: pids(layout), run_dir=layout.run_dir)
        )
    result["stack"] = {"workers": opts.workers, "parallel": opts.parallel, "world": str(world)}
    text = json.dumps(result, indent=2)
    print(text)
    if args.json_out:
        args.json_out.write_text(text)
    ok = result["finished"] == result["episodes"] and not result["log_errors"]
    if not ok:
        print("bench load: not every episode finished, or a process logged errors", file=sys.stderr)
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m services.bench.load [--quick] ...`` is ``geonav bench load ...``."""
    from services.cli.main import main as geonav

    return geonav(["bench", "load", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
