"""A bus probe: a process that only timestamps what crosses the router during the latency benchmark.

It subscribes to every observation (simulator), detection batch (perception) and applied ack
(memory) and records, per message, the receive time (``time.time_ns``, the same clock the
envelopes are stamped with on this host) next to the producer's stamp. Running it as its own idle
process keeps its event loop free, so a receive time is the delivery time, not the time a busy
loop got round to it.

    python -m services.bench.probe --zenoh tcp/127.0.0.1:7447 --out probe.json

It prints ``ready`` once subscribed and writes the records as JSON on SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import AsyncIterable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from pydantic import ValidationError

from shared import topics
from shared.bus import Bus, BusMessage, Overflow
from shared.schemas.detection import DetectionBatch
from shared.schemas.memory import AppliedAck
from shared.schemas.observation import Envelope
from shared.settings import BusSettings


@dataclass(frozen=True)
class Record:
    kind: str  # "obs" | "det" | "ack"
    episode_id: str
    step: int
    recv_ns: int
    stamp_ns: int = 0  # the producer's envelope stamp (obs: after render; det: dispatcher publish)
    attempt: int = 0
    latency_ms: float = 0.0  # det: the worker's queue + detect time
    worker: str = ""


def record_of(kind: str, msg: BusMessage, recv_ns: int) -> Record | None:
    """One record from one bus message (None when the message is not readable)."""
    try:
        env = Envelope.from_bytes(msg.attachment) if msg.attachment else None
        if kind == "ack":
            ack = AppliedAck.from_bytes(msg.payload)
            return Record("ack", ack.episode_id, ack.step, recv_ns)
        if env is None:
            return None
        if kind == "det":
            batch = DetectionBatch.from_bytes(msg.payload)
            return Record(
                "det", env.episode_id, env.step, recv_ns, env.stamp_ns, env.attempt, batch.latency_ms, batch.worker_id
            )
        return Record("obs", env.episode_id, env.step, recv_ns, env.stamp_ns, env.attempt)
    except (ValidationError, ValueError):
        return None


async def _collect(kind: str, messages: AsyncIterable[BusMessage], out: list[Record]) -> None:
    async for msg in messages:
        rec = record_of(kind, msg, time.time_ns())
        if rec is not None:
            out.append(rec)


async def serve(endpoint: str, out_path: Path) -> None:
    bus = await Bus.open(BusSettings(endpoint=endpoint), "bench-probe")
    records: list[Record] = []
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    subs = {
        "obs": bus.subscribe(topics.observations_all(), maxsize=256, overflow=Overflow.DROP_OLDEST),
        "det": bus.subscribe(topics.detections_all(), maxsize=4096),
        "ack": bus.subscribe(topics.applied_all(), maxsize=4096),
    }
    tasks = [loop.create_task(_collect(k, s, records)) for k, s in subs.items()]
    await asyncio.sleep(0.3)  # let the subscriptions reach the router before saying so
    print("ready", flush=True)
    try:
        await stop.wait()
    finally:
        for t in tasks:
            t.cancel()
        await bus.close()
        out_path.write_text(json.dumps([asdict(r) for r in records]))


def load(path: Path) -> list[Record]:
    return [Record(**r) for r in json.loads(path.read_text())]


@contextmanager
def running(
    endpoint: str, out_path: Path, timeout: float = 20.0, env: dict[str, str] | None = None
) -> Iterator[list[Record]]:
    """Run the probe around a block; the list is filled with its records when the block exits.

    ``env`` adds the probe's login on an authenticated stack (``GEONAV_ZENOH_USER``/``_PASSWORD``).
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.bench.probe", "--zenoh", endpoint, "--out", str(out_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env={**os.environ, **(env or {})},
    )
    records: list[Record] = []
    try:
        assert proc.stdout is not None
        deadline = time.monotonic() + timeout
        while proc.stdout.readline().strip() != "ready":
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("the bus probe did not start")
        yield records
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if out_path.exists():
        records.extend(load(out_path))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m services.bench.probe", description=__doc__.splitlines()[0] if __doc__ else None
    )
    p.add_argument("--zenoh", dest="endpoint", required=True, help="router endpoint")
    p.add_argument("--out", type=Path, required=True, help="where to write the records (JSON)")
    args = p.parse_args(argv)
    asyncio.run(serve(args.endpoint, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
