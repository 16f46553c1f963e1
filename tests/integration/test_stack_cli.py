"""`geonav up` → five /health 200 → `geonav status` → `geonav down` → nothing left."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import httpx
import pytest

from services.cli.stack import is_ours, pid_alive
from tests.support.ports import free_port_block
from tests.support.procs import REPO, free_port

pytestmark = [pytest.mark.integration]


def geonav(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "services.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_up_status_down(tmp_path):
    run_dir = tmp_path / "run"
    base = free_port_block(5)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    common = ["--run-dir", str(run_dir)]
    up = geonav(
        "up",
        *common,
        "--perception-workers",
        "2",
        "--base-port",
        str(base),
        "--zenoh",
        endpoint,
        "--data-dir",
        str(tmp_path / "data"),
    )
    assert up.returncode == 0, up.stderr + up.stdout
    try:
        pids = {p.stem: int(p.read_text()) for p in run_dir.glob("*.pid")}
        assert set(pids) >= {
            "supervisor",
            "router",
            "simulator",
            "perception",
            "memory",
            "reasoner",
            "orchestrator",
            "worker-w0",
            "worker-w1",
        }
        for i in range(5):
            assert httpx.get(f"http://127.0.0.1:{base + i}/health").status_code == 200
            assert httpx.get(f"http://127.0.0.1:{base + i}/live").status_code == 200
            assert "http_requests_total" in httpx.get(f"http://127.0.0.1:{base + i}/metrics").text
        st = geonav("status", *common, "--json")
        assert st.returncode == 0, st.stderr
        status = json.loads(st.stdout)
        assert all(s["health"] == "ok" for s in status["services"].values())
        assert sorted(status["workers"]) == ["w0", "w1"]
        again = geonav("up", *common, "--base-port", str(base), "--zenoh", endpoint)
        assert again.returncode == 1 and "already running" in again.stderr

        # the supervisor restarts what dies (issue 19: after kill -9 only a person brought memory back)
        for name in ("memory", "worker-w1"):
            os.kill(pids[name], signal.SIGKILL)
        deadline = time.monotonic() + 90
        while True:
            status = json.loads(geonav("status", *common, "--json").stdout)
            back = status["services"]["memory"]["health"] == "ok" and sorted(status["workers"]) == ["w0", "w1"]
            if back and status["restarts"] == {"memory": 1, "worker-w1": 1}:
                break
            assert time.monotonic() < deadline, status
        assert status["services"]["memory"]["restarts"] == 1 and status["supervisor"]["pid"]
        for name in ("memory", "worker-w1"):
            assert int((run_dir / f"{name}.pid").read_text()) != pids[name]
        text = geonav("status", *common).stdout
        assert "restarts 1" in text and "worker restarts: w1 1" in text
        pids = {p.stem: int(p.read_text()) for p in run_dir.glob("*.pid")}
    finally:
        down = geonav("down", *common)
    assert down.returncode == 0, down.stderr
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(pid_alive(p) and is_ours(p) for p in pids.values()):
        time.sleep(0.05)
    assert not any(pid_alive(p) and is_ours(p) for p in pids.values())
    assert not list(run_dir.glob("*.pid"))
    assert not (run_dir / "secrets").exists()  # the next stack gets new credentials
    assert geonav("down", *common).returncode == 0  # harmless twice


def test_up_failure_names_the_service_and_leaves_nothing_running(tmp_path):
    run_dir = tmp_path / "run"
    base = free_port_block(5)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    r = geonav(
        "up",
        "--run-dir",
        str(run_dir),
        "--base-port",
        str(base),
        "--zenoh",
        endpoint,
        "--env",
        "GEONAV_MEMORY_MERGE_RHO=7",
        "--timeout",
        "30",
    )
    assert r.returncode == 1
    assert "memory exited during start-up" in r.stderr and "merge_rho" in r.stderr
    assert not list(run_dir.glob("*.pid"))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["serve", "nosuch"], "unknown service 'nosuch'"),
        (["serve", "memory", "--port", "99999"], "bad setting port"),
        (["up", "--env", "GEONAV_API_TOKEN="], "--env GEONAV_API_TOKEN= is empty"),
    ],
)
def test_serve_bad_input_is_one_line(args, message):
    r = geonav(*args)
    assert r.returncode == 1
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("service", "env", "message"),
    [
        ("orchestrator", {"GEONAV_API_TOKEN": ""}, "GEONAV_API_TOKEN is set but empty"),
        ("memory", {"GEONAV_STACK_TOKEN": " "}, "GEONAV_STACK_TOKEN is set but empty"),
        ("simulator", {"GEONAV_SIMULATOR_HOST": "0.0.0.0"}, "refusing to serve simulator on 0.0.0.0 without"),
    ],
)
def test_an_empty_token_or_an_open_non_loopback_service_is_refused_in_one_line(service, env, message):
    """Refused before anything binds or connects: no router is needed to see the error."""
    r = subprocess.run(
        [sys.executable, "-m", "services.cli", "serve", service, "--port", str(free_port())],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        env={**{k: v for k, v in os.environ.items() if not k.endswith("_TOKEN")}, **env},
    )
    assert r.returncode == 1
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_serve_with_unreachable_router_is_one_line(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.cli",
            "serve",
            "reasoner",
            "--port",
            str(free_port()),
            "--zenoh",
            f"tcp/127.0.0.1:{free_port()}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        env={**__import__("os").environ, "GEONAV_ZENOH_OPEN_TIMEOUT_S": "0.3"},
    )
    assert r.returncode == 1
    assert "cannot reach the Zenoh router" in r.stderr
    assert "Traceback" not in r.stderr


def test_busy_port_is_one_line(router):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = geonav("serve", "memory", "--port", str(port), "--zenoh", router.endpoint)
    assert r.returncode == 1 and f"port {port} on 127.0.0.1 is already in use" in r.stderr
