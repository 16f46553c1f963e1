"""A world that fails to load is reported at once: /health says why, `geonav up` and bench stop in seconds."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from services.bench.procs import free_port
from services.simulator.datasets.writer import write_dataset
from services.simulator.synth.generate import SyntheticDataset
from tests.support.ports import free_port_block
from tests.support.procs import REPO, Proc
from tests.support.release import release_from, set_tag

pytestmark = [pytest.mark.integration]

TIF = "rgbd/birmingham_block_5.tif"
FIELD = "field 'ModelTiepoint (33922)'"
#: From the command's start: the processes' start-up (imports) plus the load failure, not the 300 s timeout.
FAIL_FAST_S = 30.0


@pytest.fixture(scope="module")
def broken_world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A release-layout world whose height GeoTIFF lost its ModelTiepoint tag."""
    base = tmp_path_factory.mktemp("broken")
    ds = SyntheticDataset(seed=3, blocks=1, size_m=160.0, mpp=0.5)
    root = release_from(write_dataset(ds, base / "generated"), base / "citynav")
    set_tag(root / TIF, 33922, "d", None)
    return root


def geonav(*args: str, timeout: float = 120.0) -> tuple[subprocess.CompletedProcess[str], float]:
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "services.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout
    )
    return proc, time.monotonic() - t0


def error_line(proc: subprocess.CompletedProcess[str], command: str) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith(f"geonav {command}: error:")]
    assert len(lines) == 1, proc.stderr
    return lines[0]


def test_simulator_health_reports_the_load_failure(router, broken_world, tmp_path):
    port = free_port()
    sim = Proc(
        ["serve", "simulator", "--port", str(port), "--zenoh", router.endpoint, "--data-dir", str(tmp_path)],
        env={"GEONAV_SIMULATOR_WORLD_DIR": str(broken_world), "GEONAV_ZENOH_LEASE_MS": "1000"},
    ).start()
    try:
        deadline = time.monotonic() + 60.0
        body: dict[str, object] = {}
        while time.monotonic() < deadline:
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/health", timeout=0.5)
            except httpx.HTTPError:
                time.sleep(0.1)
                continue
            body = r.json()
            if any(str(x).startswith("world: failed:") for x in body.get("reasons", [])):  # type: ignore[attr-defined]
                assert r.status_code == 503
                break
            time.sleep(0.1)
        reason = next(str(x) for x in body["reasons"] if str(x).startswith("world: failed:"))  # type: ignore[attr-defined]
        assert TIF in reason and FIELD in reason and "\n" not in reason
        assert sim.alive()  # stays up, unready, saying why
    finally:
        sim.stop()


def test_up_stops_at_once_naming_file_and_field(broken_world, tmp_path):
    proc, elapsed = geonav(
        "up",
        "--run-dir",
        str(tmp_path / "run"),
        "--base-port",
        str(free_port_block(5)),
        "--zenoh",
        f"tcp/127.0.0.1:{free_port()}",
        "--data-dir",
        str(tmp_path / "data"),
        "--timeout",
        "300",
        "--env",
        f"GEONAV_SIMULATOR_WORLD_DIR={broken_world}",
    )
    assert proc.returncode == 1, proc.stderr
    line = error_line(proc, "up")
    assert "the simulator could not load its world" in line and TIF in line and FIELD in line
    assert elapsed < FAIL_FAST_S, f"took {elapsed:.1f} s"
    assert not list((tmp_path / "run").glob("*.pid"))  # everything it started was stopped


def bench_nav(world: Path, tmp_path: Path, *extra: str) -> tuple[subprocess.CompletedProcess[str], float]:
    return geonav(
        "bench",
        "nav",
        "--world",
        str(world),
        "--agents",
        "greedy",
        "--episodes",
        "1",
        "--perception-workers",
        "1",
        "--run-dir",
        str(tmp_path / "run"),
        "--data-dir",
        str(tmp_path / "data"),
        "--base-port",
        str(free_port_block(5)),
        "--zenoh",
        f"tcp/127.0.0.1:{free_port()}",
        *extra,
        timeout=240.0,
    )


def test_bench_nav_stops_at_once_naming_file_and_field(broken_world, tmp_path):
    proc, elapsed = bench_nav(broken_world, tmp_path)
    assert proc.returncode == 1, proc.stderr
    line = error_line(proc, "bench")
    assert "the simulator could not load its world" in line and TIF in line and FIELD in line
    assert elapsed < FAIL_FAST_S, f"took {elapsed:.1f} s"


@pytest.mark.slow
def test_bench_nav_runs_an_episode_on_the_release(broken_world, tmp_path):
    """The same world with its tag back (and no metadata file) goes through the whole stack."""
    good = Path(shutil.copytree(broken_world, tmp_path / "good"))
    set_tag(good / TIF, 33922, "d", (0.0, 0.0, 0.0, 0.0, 160.0, 0.0))
    proc, _ = bench_nav(good, tmp_path, "--split", "val_seen", "--difficulty", "easy")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| greedy | val_seen |" in proc.stdout
