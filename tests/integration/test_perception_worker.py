"""A real worker process: bad jobs get error answers and the worker lives on; bad model dirs stop it."""

from __future__ import annotations

import asyncio
import json
import math
import os
import struct
import subprocess
import sys

import httpx
import pytest

from services.perception.synthetic import make_frame
from shared import topics
from shared.bus import Bus
from shared.frames import encode_frame, pack_observation
from shared.schemas.detection import DetectionBatch, DetectJob
from shared.schemas.observation import Envelope, FrameEncoding
from tests.support.procs import REPO, Proc, free_port

pytestmark = [pytest.mark.integration, pytest.mark.anyio]


async def _ready(bus: Bus, wid: str) -> None:
    for _ in range(200):
        if topics.liveliness("perception-worker", wid) in await bus.alive_tokens(
            topics.liveliness_of("perception-worker")
        ):
            return
        await asyncio.sleep(0.05)
    raise AssertionError(f"worker {wid} never declared its token")


def _job(step: int = 0, labels=("car",)) -> bytes:
    return DetectJob(envelope=Envelope(episode_id="e", step=step), labels=list(labels)).to_bytes()


async def test_bad_frames_get_error_batches_and_the_worker_survives(router, bus_settings):
    port = free_port()
    worker = Proc(["serve", "perception-worker", "--id", "wb", "--zenoh", router.endpoint, "--port", str(port)]).start()
    bus = await Bus.open(bus_settings, "test")
    key = topics.worker_job("wb")
    try:
        await _ready(bus, "wb")
        s = make_frame(1, step=0, episode_id="e")
        good = pack_observation(s.header, encode_frame(s.frame, FrameEncoding.RAW))
        wrong_size = pack_observation(s.header, encode_frame(s.frame[:256, :256].copy(), FrameEncoding.RAW))
        not_png = pack_observation(s.header.model_copy(update={"encoding": FrameEncoding.PNG}), b"not a png")
        small_png = pack_observation(
            s.header.model_copy(update={"encoding": FrameEncoding.PNG}),
            encode_frame(s.frame[:64, :64].copy(), FrameEncoding.PNG),
        )
        for payload, words in ((wrong_size, "bytes"), (not_png, "not a valid png"), (small_png, "64×64")):
            (reply,) = await bus.get(key, payload=payload, attachment=_job())
            batch = DetectionBatch.from_bytes(reply.payload)
            assert batch.error is not None and words in batch.error, batch.error
        # a NaN pose cannot even form a batch: an error reply naming the problem
        header = json.loads(s.header.to_bytes())
        header["pose"][0] = math.nan
        raw = json.dumps(header).encode()  # json writes NaN, which pydantic rejects as a pose
        (reply,) = await bus.get(key, payload=struct.pack(">I", len(raw)) + raw + b"x", attachment=_job())
        assert not reply.ok and b"invalid_input" in reply.payload
        (reply,) = await bus.get(key, payload=good, attachment=b"{not json")
        assert not reply.ok and b"DetectJob" in reply.payload
        (reply,) = await bus.get(key, payload=good, attachment=_job(step=5))  # envelope ≠ header
        assert "envelope" in (DetectionBatch.from_bytes(reply.payload).error or "")
        # and the worker still works
        (reply,) = await bus.get(key, payload=good, attachment=_job())
        batch = DetectionBatch.from_bytes(reply.payload)
        assert batch.error is None and batch.worker_id == "wb" and batch.backend == "classical"
        assert worker.alive()
        health = httpx.get(f"http://127.0.0.1:{port}/health", timeout=2)
        assert health.status_code == 200
        metrics = httpx.get(f"http://127.0.0.1:{port}/metrics", timeout=2).text
        assert 'perception_worker_frames_total{outcome="ok",worker="wb"}' in metrics
        assert "perception_worker_detect_seconds_bucket" in metrics
    finally:
        await bus.close()
        worker.stop()


def test_missing_model_directory_stops_the_worker_naming_the_path(router, tmp_path):
    missing = tmp_path / "no-such-gdino"
    env = {"GEONAV_WORKER_GDINO_DIR": str(missing), "GEONAV_WORKER_SAM_DIR": str(tmp_path)}
    cmd = [sys.executable, "-m", "services.cli", "serve", "perception-worker", "--backend", "gdino_sam"]
    cmd += ["--zenoh", router.endpoint]
    proc = subprocess.run(cmd, cwd=REPO, env={**os.environ, **env}, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert str(missing) in proc.stderr and "Traceback" not in proc.stderr


def test_unknown_backend_is_a_one_line_error(router):
    cmd = [
        sys.executable,
        "-m",
        "services.cli",
        "serve",
        "perception-worker",
        "--backend",
        "nope",
        "--zenoh",
        router.endpoint,
    ]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "unknown detector backend 'nope'" in proc.stderr and "Traceback" not in proc.stderr


async def test_require_cuda_without_cuda_is_unready_with_the_reason(router, bus_settings):
    port = free_port()
    worker = Proc(
        ["serve", "perception-worker", "--id", "wc", "--zenoh", router.endpoint, "--port", str(port)],
        env={"GEONAV_WORKER_REQUIRE_CUDA": "true"},
    ).start()
    bus = await Bus.open(bus_settings, "test")
    try:
        body = None
        for _ in range(200):
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/health", timeout=1)
            except httpx.HTTPError:
                await asyncio.sleep(0.1)
                continue
            body = r.json()
            if any("CUDA" in reason for reason in body["reasons"]):
                break
            await asyncio.sleep(0.1)
        assert r.status_code == 503 and body is not None
        assert any("CUDA is required" in reason for reason in body["reasons"]), body
        assert httpx.get(f"http://127.0.0.1:{port}/live", timeout=1).status_code == 200
        assert await bus.alive_tokens(topics.liveliness_of("perception-worker")) == []  # never offered work
    finally:
        await bus.close()
        worker.stop()
