"""A whole stack as real processes, with one named process killed, hung or restarted at will.

Built on ``services.cli.stack`` (the code behind ``geonav up``): the same processes, argv, PID files
and logs, in a private run directory on free ports. A restart re-runs the exact argv the process was
started with (read from ``/proc/<pid>/cmdline`` before it is killed), so a restarted memory service
gets the same data directory and a restarted orchestrator the same SQLite store.

Names are those of the run directory: ``router``, ``simulator``, ``perception``, ``memory``,
``reasoner``, ``orchestrator`` and ``worker-w0``, ``worker-w1``, ...
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from services.bench.load import log_errors
from services.cli.stack import (
    HTTP_ORDER,
    MARKER,
    StackLayout,
    build_layout,
    health,
    live_workers,
    pid_alive,
    read_pid,
    spawn,
    start_stack,
    stop_stack,
    wait_tcp,
)
from shared.clients.orchestrator import OrchestratorClient
from shared.errors import GeoNavError
from shared.schemas import EpisodeRequest, EpisodeState, EpisodeView
from tests.support.ports import free_port_block
from tests.support.procs import REPO, free_port

#: Settings every harness stack runs with: a short Zenoh lease (a hung process is noticed in about a
#: second) and a short step timeout (a lost frame is republished after 3 s, not 10 s).
FAST_FAILOVER_ENV = {
    "GEONAV_ZENOH_LEASE_MS": "1000",
    "GEONAV_ORCHESTRATOR_STEP_TIMEOUT_S": "3",
    "GEONAV_ORCHESTRATOR_STEP_RETRIES": "20",
    "GEONAV_REASONER_SEMANTIC_CLASSES": "false",
}


def generate_world(out: Path, *, seed: int = 7, blocks: int = 2) -> Path:
    """A synthetic world written once and shared by every stack of a test session."""
    if not out.exists():
        argv = ["world", "generate", "--seed", str(seed), "--out", str(out), "--blocks", str(blocks)]
        subprocess.run(
            [sys.executable, "-m", MARKER, *argv],
            cwd=REPO,
            check=True,
            capture_output=True,
            timeout=300,
        )
    return out


@dataclass
class StackHarness:
    layout: StackLayout
    root: Path
    started_s: float = 0.0
    restarts: dict[str, int] = field(default_factory=dict)

    # --- where things are -------------------------------------------------------------------

    @property
    def url(self) -> str:
        return self.layout.url("orchestrator")

    @property
    def run_dir(self) -> Path:
        return self.layout.run_dir

    def names(self) -> list[str]:
        return ["router", *HTTP_ORDER, *(f"worker-{w}" for w in self.layout.workers)]

    def pid(self, name: str) -> int:
        pid = read_pid(self.run_dir, name)
        if pid is None:
            raise KeyError(f"no PID file for {name} in {self.run_dir}")
        return pid

    def alive(self, name: str) -> bool:
        pid = read_pid(self.run_dir, name)
        return pid is not None and pid_alive(pid)

    def client(self, timeout: float = 30.0, token: str | None = None) -> OrchestratorClient:
        return OrchestratorClient(self.url, timeout=timeout, token=token)

    @contextlib.asynccontextmanager
    async def api(self, timeout: float = 30.0, token: str | None = None) -> AsyncIterator[OrchestratorClient]:
        """The public API's client, closed on exit."""
        client = self.client(timeout, token)
        try:
            yield client
        finally:
            await client.aclose()

    # --- faults -----------------------------------------------------------------------------

    def argv(self, name: str) -> list[str]:
        """The process's argv after ``python -m services.cli`` (what ``spawn`` needs to restart it)."""
        raw = Path(f"/proc/{self.pid(name)}/cmdline").read_bytes().split(b"\0")
        parts = [p.decode() for p in raw if p]
        return parts[parts.index(MARKER) + 1 :]

    def signal(self, name: str, sig: int) -> None:
        os.kill(self.pid(name), sig)

    def kill(self, name: str) -> list[str]:
        """SIGKILL the process (no shutdown hook runs); returns its argv for :meth:`restart`."""
        argv = self.argv(name)
        pid = self.pid(name)
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 10
        while pid_alive(pid) and time.monotonic() < deadline:
            with contextlib.suppress(ChildProcessError):
                os.waitpid(pid, os.WNOHANG)
            time.sleep(0.02)
        return argv

    def restart(self, name: str, argv: list[str], *, timeout: float = 120.0) -> float:
        """Start ``name`` again with ``argv`` and wait until it is healthy; returns the seconds it took."""
        started = time.monotonic()
        spawn(self.layout, name, argv)
        self.restarts[name] = self.restarts.get(name, 0) + 1
        if name == "router":
            host, port = self.layout.endpoint.split("/", 1)[1].rsplit(":", 1)
            if not wait_tcp(host, int(port), time.monotonic() + timeout):
                raise TimeoutError(f"router did not listen again:\n{self.log(name)[-2000:]}")
        elif name in HTTP_ORDER:
            self.wait_healthy([name], timeout)
        else:
            self.wait_workers([name.removeprefix("worker-")], timeout)
        return time.monotonic() - started

    def wait_healthy(self, names: list[str] | None = None, timeout: float = 60.0) -> float:
        """Wait until every named service's /health is 200; returns the seconds waited."""
        started = time.monotonic()
        pending = set(names or HTTP_ORDER)
        while pending:
            for name in sorted(pending):
                if not self.alive(name):
                    raise RuntimeError(f"{name} exited:\n{self.log(name)[-3000:]}")
                if health(self.layout.url(name), timeout=0.5)[0] == 200:
                    pending.discard(name)
            if pending:
                if time.monotonic() - started > timeout:
                    raise TimeoutError(f"not healthy after {timeout}s: {sorted(pending)}")
                time.sleep(0.05)
        return time.monotonic() - started

    def wait_workers(self, wanted: list[str], timeout: float = 60.0) -> float:
        """Wait until the perception service lists every wanted worker as usable."""
        started = time.monotonic()
        while True:
            try:
                usable = {wid for wid, w in self.workers().items() if w["usable"]}
            except (httpx.HTTPError, ValueError, KeyError):
                usable = set()
            if set(wanted) <= usable:
                return time.monotonic() - started
            if time.monotonic() - started > timeout:
                raise TimeoutError(f"workers {wanted} not usable after {timeout}s (usable: {sorted(usable)})")
            time.sleep(0.05)

    def workers_on_bus(self) -> list[str]:
        return live_workers(self.layout.endpoint, timeout=0.5)

    # --- observation ------------------------------------------------------------------------

    def log(self, name: str) -> str:
        try:
            return (self.run_dir / f"{name}.log").read_text(errors="replace")
        except OSError:
            return ""

    def error_lines(self, allow: Callable[[str, str], bool] | None = None) -> dict[str, list[str]]:
        """ERROR/CRITICAL lines and tracebacks per process log (``allow(name, line)`` exempts a line)."""
        return log_errors(self.run_dir, allow)

    def rss_bytes(self, name: str) -> int:
        """Resident memory of the process now (VmRSS), 0 when it is gone."""
        try:
            for line in Path(f"/proc/{self.pid(name)}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
        except (OSError, KeyError):
            return 0
        return 0

    def metric(self, service: str, name: str, **labels: str) -> float:
        """Sum of a Prometheus metric's samples whose labels include ``labels`` (0 when absent)."""
        from prometheus_client.parser import text_string_to_metric_families

        text = httpx.get(f"{self.layout.url(service)}/metrics", timeout=5.0).text
        total = 0.0
        for family in text_string_to_metric_families(text):
            for sample in family.samples:
                if sample.name == name and all(sample.labels.get(k) == v for k, v in labels.items()):
                    total += float(sample.value)
        return total

    def workers(self) -> dict[str, dict[str, object]]:
        """The perception dispatcher's view of each worker (``GET /v1/workers``)."""
        view = httpx.get(f"{self.layout.url('perception')}/v1/workers", timeout=2.0).json()
        return {str(w["worker_id"]): w for w in view["workers"]}

    def stop(self) -> None:
        for name in self.names():  # a hung process would ignore SIGTERM
            with contextlib.suppress(KeyError, ProcessLookupError):
                self.signal(name, signal.SIGCONT)
        stop_stack(self.run_dir, grace=5.0)


def start(
    root: Path,
    *,
    workers: int = 2,
    env: dict[str, str] | None = None,
    world_dir: Path | None = None,
    timeout: float = 240.0,
) -> StackHarness:
    """Router, five services and ``workers`` perception workers on free ports under ``root``."""
    merged = {**FAST_FAILOVER_ENV, **(env or {})}
    if world_dir is not None:
        merged.setdefault("GEONAV_SIMULATOR_WORLD_DIR", str(world_dir))
    args = argparse.Namespace(
        run_dir=root / "run",
        perception_workers=workers,
        worker_backend="classical",
        endpoint=f"tcp/127.0.0.1:{free_port()}",
        base_port=free_port_block(5),
        data_dir=root / "data",
        env=[f"{k}={v}" for k, v in merged.items()],
    )
    layout = build_layout(args)
    started = time.monotonic()
    with open(os.devnull, "w") as quiet:
        start_stack(layout, timeout=timeout, out=quiet)
    harness = StackHarness(layout, root, started_s=time.monotonic() - started)
    harness.wait_workers(layout.workers, timeout)
    return harness


@contextlib.contextmanager
def running(root: Path, **kw: object) -> Iterator[StackHarness]:
    harness = start(root, **kw)  # type: ignore[arg-type]
    try:
        yield harness
    finally:
        harness.stop()


# --- episodes through the public API ----------------------------------------------------------

DONE = (EpisodeState.FINISHED, EpisodeState.FAILED, EpisodeState.CANCELLED)

#: Called on every poll with the latest views; returns True once it has done its job (a fault).
Trigger = Callable[[dict[str, EpisodeView]], bool]


@dataclass(frozen=True)
class Outcome:
    """What one finished run produced: its metrics and the actions it executed, step by step."""

    episode_id: str
    view: EpisodeView
    steps: tuple[int, ...]  # the trajectory's steps, start (0) included
    actions: tuple[str, ...]  # the executed actions, steps 1..n
    trace_kinds: tuple[str, ...]

    @property
    def result(self) -> dict[str, object]:
        """Everything that must not change under a fault: metrics (NE, SR, OSR, SPL, path, steps,
        the distance after every step) and the action sequence."""
        assert self.view.metrics is not None, (self.episode_id, self.view.status, self.view.error)
        return {"metrics": self.view.metrics.model_dump(), "actions": self.actions}


async def submit(
    client: OrchestratorClient, requests: list[EpisodeRequest], keys: list[str] | None = None
) -> list[str]:
    ids = []
    for i, req in enumerate(requests):
        accepted = await client.submit(req, idempotency_key=keys[i] if keys else None)
        ids.append(accepted.id)
    return ids


async def wait_done(
    client: OrchestratorClient,
    ids: list[str],
    *,
    timeout: float = 300.0,
    poll_s: float = 0.2,
    trigger: Trigger | None = None,
) -> dict[str, EpisodeView]:
    """Poll until every episode has ended; ``trigger`` runs (in a thread) on every poll until it fires.

    Reads that fail (the orchestrator is down or restarting) are retried on the next poll.
    """
    deadline = time.monotonic() + timeout
    views: dict[str, EpisodeView] = {}
    fired = trigger is None
    while True:
        for eid in ids:
            if eid in views and views[eid].status in DONE:
                continue
            try:
                views[eid] = await client.episode(eid)
            except GeoNavError:
                continue
        if not fired and trigger is not None:
            fired = await asyncio.to_thread(trigger, dict(views))
        if fired and all(eid in views and views[eid].status in DONE for eid in ids):
            return views
        if time.monotonic() > deadline:
            left = {e: (v.status.value, v.step) for e, v in views.items() if v.status not in DONE}
            raise TimeoutError(f"episodes not done after {timeout:.0f}s (fault fired: {fired}): {left}")
        await asyncio.sleep(poll_s)


async def outcome(client: OrchestratorClient, view: EpisodeView) -> Outcome:
    trajectory = await client.trajectory(view.id)
    trace = await client.trace(view.id)
    points = trajectory["points"]
    return Outcome(
        episode_id=view.id,
        view=view,
        steps=tuple(int(p["step"]) for p in points),
        actions=tuple(str(p["action"]) for p in points[1:]),
        trace_kinds=tuple(str(e["kind"]) for e in trace["entries"]),
    )


async def run_episodes(
    client: OrchestratorClient,
    requests: list[EpisodeRequest],
    *,
    keys: list[str] | None = None,
    timeout: float = 300.0,
    trigger: Trigger | None = None,
) -> list[Outcome]:
    """Submit, wait (firing ``trigger`` on the way), and read back every run, in request order."""
    ids = await submit(client, requests, keys)
    views = await wait_done(client, ids, timeout=timeout, trigger=trigger)
    return [await outcome(client, views[eid]) for eid in ids]


def when_any_at_step(step: int, fault: Callable[[], None]) -> Trigger:
    """A trigger that runs ``fault`` once any episode is running at ``step`` or later."""

    def trigger(views: dict[str, EpisodeView]) -> bool:
        if any(v.status is EpisodeState.RUNNING and v.step >= step for v in views.values()):
            fault()
            return True
        return False

    return trigger


def memory_summary(harness: StackHarness, episode_id: str) -> dict[str, object]:
    r = httpx.get(f"{harness.layout.url('memory')}/v1/episodes/{episode_id}/summary", timeout=10.0)
    r.raise_for_status()
    return dict(r.json())
