"""A frame's way to a worker and back: inline through the dispatcher vs by reference, same run.

What ``bench perf`` calls *frame transport + dispatch* (observation stamped → detections published,
minus the worker's own queue + detect time), measured on its own: a router, the real perception
service (the dispatcher) and one real worker process, with this process as the simulator. Frames
alternate between the two paths, so both see the same machine load:

- ``inline``: the observation carries the 786 KB frame; the dispatcher relays it with the job
  (simulator → router → dispatcher → router → worker);
- ``by_reference``: the observation carries the header only; the frame waits in the simulator's
  :class:`~services.simulator.frame_store.FrameStore` and the assigned worker fetches it
  (simulator → router → worker). The fetch counts as transport, not as the worker's time.

One frame is in flight at a time, as in an episode (the next step waits for this one's batch).
Paths alternate in blocks of :data:`BLOCK` frames, and the dispatcher's own histograms are read
between blocks, so each path's mean also splits into its parts (``breakdown_mean_ms``):
``inbound`` (observation put → the dispatcher has it), ``dispatcher`` (its queueing, judging and
publishing), ``job_round_trip`` (job sent → reply, less the worker's queue + detect time; a fetch
by reference falls here).
"""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import httpx

from services.bench.procs import free_port
from services.bench.stats import summary_ms
from services.perception.synthetic import make_frame
from services.simulator.frame_store import FrameStore
from shared import topics
from shared.bus import Bus, BusMessage
from shared.errors import BusTimeout
from shared.frames import encode_frame, pack_observation
from shared.schemas.detection import DetectionBatch
from shared.schemas.observation import Envelope, FrameEncoding, ObservationHeader
from shared.settings import BusSettings

MODES = ("inline", "by_reference")
WARMUP = 10
BLOCK = 10
#: A frame whose batch has not come back after this long was dropped (DROP, as the simulator puts).
LOST_AFTER_S = 10.0
READY_WITHIN_S = 120.0
DISTINCT_FRAMES = 8  # synthetic scenes cycled through (the detector's cost varies a little by scene)


@contextmanager
def _processes(endpoint: str) -> Iterator[str]:
    """A worker and the perception service on ``endpoint``; yields the service's URL once healthy."""
    port = free_port()
    env = {**os.environ, "GEONAV_ZENOH_LEASE_MS": "2000"}
    with tempfile.TemporaryDirectory(prefix="geonav-dispatch-") as data:
        cli = [sys.executable, "-m", "services.cli", "serve"]
        worker = _quiet([*cli, "perception-worker", "--id", "bench-w1", "--zenoh", endpoint], env)
        service = _quiet([*cli, "perception", "--port", str(port), "--zenoh", endpoint, "--data-dir", data], env)
        url = f"http://127.0.0.1:{port}"
        try:
            _wait_healthy(url, service)
            yield url
        finally:
            for p in (service, worker):
                p.terminate()
                p.wait(10)


def _quiet(argv: list[str], env: dict[str, str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def _wait_healthy(url: str, proc: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + READY_WITHIN_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the perception service exited ({proc.returncode}) before it was healthy")
        try:
            if httpx.get(f"{url}/health", timeout=1.0).status_code == 200:  # healthy: a worker is live
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise TimeoutError(f"the perception service was not healthy within {READY_WITHIN_S:.0f} s")


class _Source:
    """The simulator's side: puts observations (inline or by reference) and waits for each batch."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.store = FrameStore()
        self.store.serve(bus)
        frames = [make_frame(900 + i, step=0) for i in range(DISTINCT_FRAMES)]
        self.scenes = [(f.header, encode_frame(f.frame, FrameEncoding.RAW)) for f in frames]
        self.batches: asyncio.Queue[BusMessage] = asyncio.Queue()
        self.subscription = bus.subscribe(topics.detections_all(), maxsize=256)
        self.seq = 0

    async def pump(self) -> None:
        async for msg in self.subscription:
            self.batches.put_nowait(msg)

    async def one(self, mode: str, lost_after_s: float = LOST_AFTER_S) -> tuple[float, float] | None:
        """Seconds of transport + dispatch for one frame, and of the worker's own queue + detect;
        None when its batch did not come back."""
        seq, self.seq = self.seq, self.seq + 1
        episode = f"bench-{mode.replace('_', '-')}"
        scene, frame = self.scenes[seq % len(self.scenes)]
        header = ObservationHeader.model_validate(scene.model_dump() | {"episode_id": episode, "step": seq})
        if mode == "by_reference":
            self.store.hold(episode, seq, frame, None)
            frame = b""
        env = Envelope(episode_id=episode, step=seq, seq=seq, producer="simulator")
        await self.bus.put(topics.observation(episode), pack_observation(header, frame), attachment=env.to_bytes())
        deadline = time.monotonic() + lost_after_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                msg = await asyncio.wait_for(self.batches.get(), left)
            except TimeoutError:
                return None
            batch = DetectionBatch.from_bytes(msg.payload)
            if (batch.episode_id, batch.step) != (episode, seq) or msg.attachment is None:
                continue  # a late batch of an earlier frame
            published = Envelope.from_bytes(msg.attachment).stamp_ns
            worker = batch.latency_ms / 1e3
            return (published - env.stamp_ns) / 1e9 - worker, worker
        return None


#: The dispatcher's histograms the breakdown reads (sum and count of each).
RECEIVE_TO_PUBLISH, DISPATCH_TO_REPLY = "perception_frame_seconds", "perception_worker_latency_seconds"


class _Parts:
    """Sums per path for the mean breakdown: the bench's own times and the dispatcher's histograms."""

    def __init__(self) -> None:
        self.transport = self.worker = 0.0
        self.frames = 0
        self.histograms = {RECEIVE_TO_PUBLISH: [0.0, 0.0], DISPATCH_TO_REPLY: [0.0, 0.0]}  # sum, count

    def add_histograms(self, before: dict[str, float], after: dict[str, float]) -> None:
        for name, acc in self.histograms.items():
            acc[0] += after[f"{name}_sum"] - before[f"{name}_sum"]
            acc[1] += after[f"{name}_count"] - before[f"{name}_count"]

    def mean_ms(self) -> dict[str, float]:
        def mean(name: str) -> float:
            total, count = self.histograms[name]
            return total / count if count else float("nan")

        frames = max(self.frames, 1)
        transport, worker = self.transport / frames, self.worker / frames
        dispatcher = mean(RECEIVE_TO_PUBLISH) - mean(DISPATCH_TO_REPLY)
        job = mean(DISPATCH_TO_REPLY) - worker
        parts = {
            "transport": transport,
            "inbound": transport - job - dispatcher,
            "dispatcher": dispatcher,
            "job_round_trip": job,
            "worker": worker,
        }
        return {k: round(v * 1000, 3) for k, v in parts.items()}


def _scrape(url: str) -> dict[str, float]:
    names = [f"{h}_{part}" for h in (RECEIVE_TO_PUBLISH, DISPATCH_TO_REPLY) for part in ("sum", "count")]
    text = httpx.get(f"{url}/metrics", timeout=5.0).text
    out = dict.fromkeys(names, 0.0)
    for line in text.splitlines():
        name = line.split("{", 1)[0].split(" ", 1)[0]
        if name in out:
            out[name] += float(line.rsplit(" ", 1)[1])
    return out


async def _measure(endpoint: str, url: str, n: int) -> dict[str, Any]:
    bus = await Bus.open(BusSettings(endpoint=endpoint), "bench-dispatch")
    source = _Source(bus)
    pump = asyncio.create_task(source.pump(), name="bench-dispatch-batches")
    try:
        deadline = time.monotonic() + READY_WITHIN_S
        while await source.one(MODES[source.seq % 2], 2.0) is None:  # until the routes exist
            if time.monotonic() > deadline:
                raise BusTimeout(f"no detection batch within {READY_WITHIN_S:.0f} s of the stack's start")
        for i in range(2 * WARMUP):
            await source.one(MODES[i % 2])
        times: dict[str, list[float]] = {m: [] for m in MODES}
        lost = dict.fromkeys(MODES, 0)
        parts = {m: _Parts() for m in MODES}
        left = dict.fromkeys(MODES, n)
        while any(left.values()):
            for mode in MODES:
                before = await asyncio.to_thread(_scrape, url)
                for _ in range(min(BLOCK, left[mode])):
                    took = await source.one(mode)
                    if took is None:
                        lost[mode] += 1
                        continue
                    times[mode].append(took[0])
                    parts[mode].transport += took[0]
                    parts[mode].worker += took[1]
                    parts[mode].frames += 1
                left[mode] -= min(BLOCK, left[mode])
                parts[mode].add_histograms(before, await asyncio.to_thread(_scrape, url))
        return {m: summary_ms(times[m]) | {"lost": lost[m], "breakdown_mean_ms": parts[m].mean_ms()} for m in MODES}
    finally:
        pump.cancel()
        await asyncio.gather(pump, return_exceptions=True)
        await bus.close()


def _metric(url: str, name: str) -> float:
    total = 0.0
    for line in httpx.get(f"{url}/metrics", timeout=5.0).text.splitlines():
        if line.startswith(name) and not line.startswith("#"):
            total += float(line.rsplit(" ", 1)[1])
    return total


def run(endpoint: str, n: int = 100) -> dict[str, Any]:
    """Both paths through the router at ``endpoint``: medians and p99 of ``n`` frames each, and the
    bytes the dispatcher sent its worker per job."""
    with _processes(endpoint) as url:
        out = asyncio.run(_measure(endpoint, url, n))
        jobs = _metric(url, "perception_worker_latency_seconds_count")
        out["job_bytes_per_frame"] = round(_metric(url, "perception_job_payload_bytes_total") / max(jobs, 1.0))
        out["frames_by_reference"] = int(_metric(url, "perception_frames_by_reference_total"))
    inline, by_ref = out["inline"]["median_ms"], out["by_reference"]["median_ms"]
    out["ratio_by_reference_over_inline_median"] = round(by_ref / inline, 3) if inline > 0 else None
    return out
