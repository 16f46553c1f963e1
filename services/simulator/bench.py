"""Simulator benchmark: step + render, block generation, world loading (numbers for docs/benchmarks).

``python -m services.simulator.bench [--quick] [--images docs/img] [--json]``. Measures, in process:

- ``step_render_ms``: ``Simulator.step`` + rendering the 512² frame (median/p95 over many steps);
- ``step_render_publish_payload_ms``: the same plus building the raw Zenoh payload (encode + pack);
- ``generate_block_s``: one 400 m block at 0.2 m/px (layout, orthophoto, descriptions, episodes);
- ``write_world_s`` / ``load_world_s``: writing the default 4-block world, and reading it back with
  every orthophoto decoded (what the service does before /health turns ready);
- ``service_step_{http,zenoh}_ms``: one step round trip from a client to a real simulator process
  (behind a real Zenoh router), over HTTP and over the step queryable (observation published each step).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np

from services.simulator.core import Simulator
from services.simulator.datasets.citynav import CityNavDataset
from services.simulator.datasets.writer import write_dataset
from services.simulator.inspection import map_picture
from services.simulator.readiness import load_failure
from services.simulator.render import render_view
from services.simulator.synth.describe import N_PATTERNS, USED_RELATIONS
from services.simulator.synth.generate import SyntheticDataset
from services.simulator.world import Dataset
from shared.errors import Unavailable
from shared.frames import encode_frame, pack_observation
from shared.geometry import Pose4D
from shared.schemas.actions import Action
from shared.schemas.episode import SimEpisodeCreate
from shared.schemas.observation import FrameEncoding

MOVES = [a for a in Action if a is not Action.STOP]


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q))


def bench_steps(ds: Dataset, steps: int) -> dict[str, float]:
    sim = Simulator(ds, max_episodes=10_000)
    rng = np.random.default_rng(0)
    eps = ds.episodes()
    plain: list[float] = []
    with_payload: list[float] = []
    ep = sim.create(SimEpisodeCreate(dataset_episode=eps[0].episode_id, max_steps=1000))
    for i in range(steps):
        if ep.done:
            ep = sim.create(SimEpisodeCreate(dataset_episode=eps[i % len(eps)].episode_id, max_steps=1000))
        action = MOVES[int(rng.integers(len(MOVES)))]
        t0 = time.perf_counter()
        sim.step(ep.id, action)
        frame = ep.frame()
        t1 = time.perf_counter()
        pack_observation(ep.header(FrameEncoding.RAW), encode_frame(frame, FrameEncoding.RAW))
        t2 = time.perf_counter()
        plain.append((t1 - t0) * 1e3)
        with_payload.append((t2 - t0) * 1e3)
    return {
        "step_render_ms_median": statistics.median(plain),
        "step_render_ms_p95": _pct(plain, 95),
        "step_render_publish_payload_ms_median": statistics.median(with_payload),
        "steps_measured": float(steps),
    }


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _spawn(argv: list[str], env: dict[str, str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli", *argv],
        env={**os.environ, **env},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


async def _service_round_trips(url: str, endpoint: str, episode: str, steps: int) -> dict[str, float]:
    from shared.bus import Bus
    from shared.clients.simulator import SimulatorBusClient, SimulatorClient
    from shared.settings import BusSettings

    bus = await Bus.open(BusSettings(endpoint=endpoint), "bench")
    out: dict[str, float] = {}
    try:
        async with SimulatorClient(url) as http:
            zsim = SimulatorBusClient(bus)
            for via in ("http", "zenoh"):
                times = []
                for i in range(steps):
                    if i % 150 == 0:
                        eid = f"bench-{via}-{i}"
                        await http.create_episode(SimEpisodeCreate(dataset_episode=episode, episode_id=eid))
                    action = MOVES[i % 8]
                    t0 = time.perf_counter()
                    if via == "http":
                        await http.step(eid, action)
                    else:
                        await zsim.step(eid, action)
                    times.append((time.perf_counter() - t0) * 1e3)
                out[f"service_step_{via}_ms_median"] = statistics.median(times[10:])
                out[f"service_step_{via}_ms_p95"] = _pct(times[10:], 95)
    finally:
        await bus.close()
    return out


def _wait_ready(url: str, proc: subprocess.Popen[bytes], deadline: float) -> None:
    """Until the simulator's /health is 200; its world failing to load (or the process exiting) stops at once."""
    last = "no answer"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise Unavailable(f"the simulator exited with code {proc.returncode} during start-up")
        try:
            r = httpx.get(f"{url}/health", timeout=0.5)
        except httpx.HTTPError as exc:
            last = type(exc).__name__
        else:
            if r.status_code == 200:
                return
            reasons = _reasons(r)
            failure = load_failure(reasons)
            if failure is not None:
                raise Unavailable(f"the simulator could not load its world: {failure}")
            last = "; ".join(str(x) for x in reasons) or f"HTTP {r.status_code}"
        time.sleep(0.1)
    raise Unavailable(f"the simulator was not ready in time ({last})")


def _reasons(r: httpx.Response) -> list[object]:
    try:
        body = r.json()
    except ValueError:
        return []
    reasons = body.get("reasons") if isinstance(body, dict) else None
    return list(reasons) if isinstance(reasons, list) else []


def bench_service(root: Path, episode: str, steps: int) -> dict[str, float]:
    """Step round trips against a real router + simulator process (HTTP vs the Zenoh queryable)."""
    zport, hport = _free_port(), _free_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    router = _spawn(["serve", "router", "--zenoh", endpoint], {})
    sim = None
    try:
        time.sleep(1.0)
        env = {"GEONAV_SIMULATOR_WORLD_DIR": str(root)}
        sim = _spawn(["serve", "simulator", "--port", str(hport), "--zenoh", endpoint], env)
        url = f"http://127.0.0.1:{hport}"
        _wait_ready(url, sim, time.monotonic() + 60.0)
        return asyncio.run(_service_round_trips(url, endpoint, episode, steps))
    finally:
        for proc in (sim, router):
            if proc is not None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()


def run(quick: bool = False, images: Path | None = None, service: bool = True) -> dict[str, Any]:
    out: dict[str, Any] = {"machine": f"{os.cpu_count()} CPU cores, no GPU", "python": sys.version.split()[0]}
    gen_times = []
    for k in range(1 if quick else 3):
        t0 = time.perf_counter()
        SyntheticDataset(seed=100 + k, blocks=1)
        gen_times.append(time.perf_counter() - t0)
    out["generate_block_s_median"] = statistics.median(gen_times)
    out["generate_block_runs"] = len(gen_times)
    t0 = time.perf_counter()
    default = SyntheticDataset(seed=7, blocks=4)
    out["generate_default_world_s"] = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "world"
        t0 = time.perf_counter()
        write_dataset(default, root)
        out["write_world_s"] = time.perf_counter() - t0
        loads = []
        ds: CityNavDataset | None = None
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            ds = CityNavDataset(root)
            for w in ds.worlds():
                w.raster()
            loads.append(time.perf_counter() - t0)
        assert ds is not None
        out["load_world_s_median"] = statistics.median(loads)
        out["world_maps"] = len(ds.map_names())
        out["world_episodes"] = len(ds.episodes())
        out.update(bench_steps(ds, 500 if quick else 5000))
        if service:
            out.update(bench_service(root, ds.episodes()[0].episode_id, 200 if quick else 1000))
        if images is not None:
            images.mkdir(parents=True, exist_ok=True)
            eps = ds.episodes(map_name="synthetic_block_0")
            e = next((x for x in eps if "between" in x.instruction), eps[0])  # a car in a lot row
            w = ds.world(e.map_name)
            target = e.target_position
            pose = Pose4D(target.x + 12.0, target.y - 9.0, w.ground_level + 50.0, e.start_pose.yaw)
            frame = render_view(w, pose, 512)
            cv2.imwrite(str(images / "sim_frame.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            cv2.imwrite(str(images / "sim_world.png"), map_picture(w, 1000), [cv2.IMWRITE_PNG_COMPRESSION, 9])
            out["frame_pose"] = list(pose)
            out["frame_map"] = e.map_name
    out["templates"] = N_PATTERNS
    out["relation_types"] = len(USED_RELATIONS)
    out["relations"] = USED_RELATIONS
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m services.simulator.bench", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--images", type=Path, help="also write sim_frame.png and sim_world.png into this folder")
    p.add_argument("--no-service", action="store_true", help="skip the router + simulator process round trips")
    args = p.parse_args(argv)
    print(json.dumps(run(args.quick, args.images, not args.no_service), indent=2))  # noqa: T201
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
