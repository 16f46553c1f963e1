"""Measured figures of the perception service: ``python -m services.perception.bench [--quick]``.

- ``classical``: detector frames/s at 512² on one core (frames from a simulator world with
  ``--world``, else the self-contained synthetic frames), per-class accuracy when ground truth exists;
- ``worker_path``: a worker's whole job path in-process (parse the payload, detect, serialise);
- ``gdino_sam_tiny``: the open-vocabulary path with tiny random models on the CPU (shape of the cost,
  not real-model speed; real sizes: ``services.perception.tools.gpu_bench`` on a GPU);
- ``failover`` (not with ``--quick``): a router, two real worker processes and an in-process
  dispatcher; one worker is SIGKILLed, then (fresh stack) SIGSTOPped, mid-stream with a 1 s lease:
  how long until every frame that was in flight at it was published by the other worker.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from services.perception.detector import create_detector
from services.perception.evaluation import evaluate
from services.perception.phrases import DEFAULT_LABELS
from services.perception.synthetic import make_frame
from shared.settings import PerceptionWorkerSettings

FrameList = list[tuple[np.ndarray, Any, list[Any]]]


def _frames(world: Path | None, n: int) -> tuple[str, FrameList]:
    if world is not None:
        from services.perception.tools.sim_frames import eval_frames

        return f"simulator world {world}", [
            (f.frame, f.header, f.truth) for f in eval_frames(world, split=None, frames=n)
        ]
    from services.perception.evaluation import TruthObject

    out: FrameList = []
    for i in range(n):
        s = make_frame(i, step=i)
        out.append((s.frame, s.header, [TruthObject(t.label, t.centroid, t.length_m, (), t.color) for t in s.truth]))
    return "synthetic frames (services.perception.synthetic)", out


def bench_classical(frames: FrameList) -> dict[str, Any]:
    import cv2

    cv2.setNumThreads(1)  # one worker = one core
    detector = create_detector(PerceptionWorkerSettings())
    detector.warmup()
    board = evaluate(frames, detector, DEFAULT_LABELS)
    return board.summary()


def bench_worker_path(frames: FrameList) -> dict[str, Any]:
    from services.perception.jobs import batch_for, parse_job
    from shared.frames import encode_frame, pack_observation
    from shared.schemas.detection import DetectJob
    from shared.schemas.observation import Envelope, FrameEncoding

    detector = create_detector(PerceptionWorkerSettings())
    detector.warmup()
    jobs = []
    for frame, header, _ in frames:
        payload = pack_observation(header, encode_frame(frame, FrameEncoding.RAW))
        job = DetectJob(envelope=Envelope(episode_id=header.episode_id, step=header.step), labels=list(DEFAULT_LABELS))
        jobs.append((payload, job.to_bytes()))
    parse = detect = serialise = 0.0
    size = 0
    for payload, att in jobs:
        t0 = time.perf_counter()
        parsed = parse_job(payload, att)
        t1 = time.perf_counter()
        assert parsed.frame is not None
        dets = detector.detect([parsed.frame], [parsed.header], list(parsed.labels))[0]
        t2 = time.perf_counter()
        batch = batch_for(parsed.header, worker_id="bench", backend="classical")
        batch.detections = dets
        size += len(batch.to_bytes())
        t3 = time.perf_counter()
        parse, detect, serialise = parse + t1 - t0, detect + t2 - t1, serialise + t3 - t2
    n = len(jobs)
    return {
        "frames": n,
        "frames_per_s": round(n / (parse + detect + serialise), 2),
        "parse_ms": round(parse / n * 1000, 3),
        "detect_ms": round(detect / n * 1000, 3),
        "serialise_ms": round(serialise / n * 1000, 3),
        "batch_kb": round(size / n / 1024, 1),
    }


def bench_gdino_tiny(n: int) -> dict[str, Any]:
    import torch

    from services.perception.tools.tiny_models import save_tiny_gdino, save_tiny_sam

    torch.manual_seed(0)
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        gd, sam = save_tiny_gdino(Path(tmp) / "g"), save_tiny_sam(Path(tmp) / "s")
        detector = create_detector(
            PerceptionWorkerSettings(backend="gdino_sam", gdino_dir=gd, sam_dir=sam, device="cpu")
        )
        detector.warmup()
        frames = [make_frame(i) for i in range(n)]
        started = time.perf_counter()
        count = 0
        for s in frames:
            count += len(detector.detect([s.frame], [s.header], list(DEFAULT_LABELS))[0])
        elapsed = time.perf_counter() - started
    return {"frames": n, "frames_per_s": round(n / elapsed, 2), "detections_per_frame": round(count / n, 1)}


# --- failover -------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _spawn(args: list[str], env: dict[str, str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli", *args],
        env={**os.environ, **env},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


async def _failover_once(how: str, frames: int = 40) -> dict[str, Any]:
    from prometheus_client import CollectorRegistry

    from services.perception.dispatcher import Dispatcher
    from services.perception.dispatcher_metrics import DispatcherMetrics
    from shared import topics
    from shared.bus import Bus
    from shared.frames import encode_frame, pack_observation
    from shared.schemas.detection import DetectionBatch
    from shared.schemas.observation import Envelope, FrameEncoding
    from shared.settings import BusSettings, PerceptionSettings

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    env = {"GEONAV_ZENOH_LEASE_MS": "1000"}
    router = _spawn(["serve", "router", "--zenoh", endpoint], env)
    procs: list[subprocess.Popen[bytes]] = []
    bus_settings = BusSettings(endpoint=endpoint, lease_ms=1000, open_timeout_s=20)
    try:
        bus = await Bus.open(bus_settings, "bench") if await _retry_open(bus_settings) else None
        assert bus is not None
        procs = [_spawn(["serve", "perception-worker", "--id", w, "--zenoh", endpoint], env) for w in ("w1", "w2")]
        settings = PerceptionSettings(bus=bus_settings, instance_id="bench")
        dispatcher = Dispatcher(bus, settings, DispatcherMetrics(CollectorRegistry()), lambda _: DEFAULT_LABELS)
        dispatcher.start()
        for _ in range(600):
            if dispatcher.pool.usable_count() == 2:
                break
            await asyncio.sleep(0.05)
        sub = bus.subscribe(topics.detections_all(), maxsize=4096)
        await asyncio.sleep(0.3)
        arrivals: dict[tuple[str, int], float] = {}

        async def collect() -> None:
            async for msg in sub:
                b = DetectionBatch.from_bytes(msg.payload)
                arrivals[(b.episode_id, b.step)] = time.monotonic()
                if len(arrivals) >= frames:
                    return

        payloads = []
        for i in range(frames):
            s = make_frame(i, step=i, episode_id="bench")
            payloads.append(pack_observation(s.header, encode_frame(s.frame, FrameEncoding.RAW)))
        collector = asyncio.ensure_future(collect())
        t_fail = 0.0
        in_flight: list[tuple[str, int]] = []
        for i, payload in enumerate(payloads):
            envelope = Envelope(episode_id="bench", step=i).to_bytes()
            await bus.put(topics.observation("bench"), payload, attachment=envelope)
            if i == frames // 3:  # a backlog has built up: the victim has frames in flight now
                w1 = dispatcher.pool.workers.get("w1")
                jobs = dispatcher.jobs
                in_flight = [
                    (jobs[j].episode_id, jobs[j].header.step) for j in (w1.inflight if w1 else {}) if j in jobs
                ]
                t_fail = time.monotonic()
                os.kill(procs[0].pid, signal.SIGKILL if how == "sigkill" else signal.SIGSTOP)
            await asyncio.sleep(0.01)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(collector, 60)
        lost = frames - len(arrivals)
        moved = [arrivals[k] - t_fail for k in in_flight if k in arrivals]
        await dispatcher.close()
        await bus.close()
        return {
            "frames": frames,
            "lost": lost,
            "in_flight_at_failure": len(in_flight),
            "max_redispatch_s": round(max(moved), 3) if moved else None,
        }
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p.pid, signal.SIGCONT)
                p.kill()
        router.terminate()
        router.wait(10)


async def _retry_open(settings: Any) -> bool:
    from shared.bus import wait_for_router

    bus = await wait_for_router(settings, "bench-probe", timeout=20)
    await bus.close()
    return True


def bench_failover() -> dict[str, Any]:
    return {how: asyncio.run(_failover_once(how)) for how in ("sigkill", "sigstop")}


def run(world: Path | None, quick: bool) -> dict[str, Any]:
    n = 20 if quick else 100
    source, frames = _frames(world, n)
    report: dict[str, Any] = {"machine": f"{os.cpu_count()} CPU cores, no GPU", "frames_source": source}
    report["classical"] = bench_classical(frames)
    report["worker_path"] = bench_worker_path(frames)
    report["gdino_sam_tiny"] = bench_gdino_tiny(2 if quick else 5)
    if not quick:
        report["failover"] = bench_failover()
    return report


def _say(*parts: object, flush: bool = True) -> None:
    """Progress and results go to stdout: this is a command-line tool."""
    sys.stdout.write(" ".join(str(p) for p in parts) + "\n")
    if flush:
        sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="services.perception.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames, no failover run")
    parser.add_argument("--world", type=Path, help="a world from `geonav world generate` (default: synthetic frames)")
    parser.add_argument("--json", type=Path, help="also write the report to this file")
    args = parser.parse_args(argv)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    report = run(args.world, args.quick)
    text = json.dumps(report, indent=2)
    _say(text)
    if args.json:
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
