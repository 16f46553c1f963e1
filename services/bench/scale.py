"""``geonav bench scale``: episodes/min with 1 and 2 orchestrator replicas on one PostgreSQL, and the hand-over.

One stack (router, simulator, perception, memory, reasoner, perception workers: one replica each)
and a throwaway PostgreSQL cluster (:mod:`services.bench.pgcluster`). The same episodes (same ids and
seeds, so the same trajectories) run three times:

1. through replica ``orch-a`` alone;
2. through one replica with twice the episodes in flight (``orch-a`` stopped, ``orch-c`` in its place):
   the control, since a second replica also doubles what is in flight;
3. with ``orch-a`` back and a second replica ``orch-b`` on the same database (half the submissions to
   each; who runs what is decided by the row-locked claims, not by where it was submitted);
4. on both again, and as soon as ``orch-a`` runs an episode it is killed with SIGKILL: no lease is
   handed back. The *hand-over time* is from the kill to the first step of the last of its episodes
   that ``orch-b`` took over: the lease running out (``GEONAV_ORCHESTRATOR_LEASE_S``), the next claim
   poll, and the episode's start on the survivor.

Each replica runs ``parallel`` episodes at once, so two replicas have twice the episodes in flight;
what they share (memory, simulator, perception, the CPU) decides whether that is faster, and phase 2
tells a second replica's gain from the gain of more episodes in flight. Every phase's results are
compared with phase 1's episode by episode.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from services.bench import machine, pgcluster, stackrun
from services.cli.stack import MARKER, health, pid_alive, read_pid, spawn
from services.cli.stack_layout import StackLayout, argv_of
from services.cli.stack_secrets import StackSecrets
from shared.clients.orchestrator import OrchestratorClient
from shared.errors import ConfigError
from shared.schemas import EpisodeRequest, EpisodeState, EpisodeView

#: Where its stack keeps its run files and data (beside the other benches', never a user's stack).
RUN_DIRS = (Path(".geonav/bench/scale-run"), Path(".geonav/bench/scale-data"))
DONE = (EpisodeState.FINISHED, EpisodeState.FAILED, EpisodeState.CANCELLED)


@dataclass(frozen=True)
class ScaleSettings:
    episodes: int = 12
    max_steps: int = 25
    parallel: int = 4  # episodes in flight per replica
    workers: int = 2
    lease_s: float = 15.0  # the deployment default: the hand-over figure is the one a deployment sees
    claim_poll_s: float = 1.0
    seed: int = 7
    blocks: int = 2


FULL = ScaleSettings()
#: A check of the machinery (numbers not for the report): fewer, shorter episodes, a short lease.
QUICK = ScaleSettings(episodes=6, max_steps=15, lease_s=5.0)


class Replica:
    """A second orchestrator of the running stack: its argv on another port, under its own owner name."""

    def __init__(
        self, layout: StackLayout, owner: str, port: int, *, env: dict[str, str] | None = None, timeout: float = 90.0
    ) -> None:
        argv = argv_of(layout, "orchestrator")
        argv[argv.index("--port") + 1] = str(port)
        env = {
            **os.environ,
            **layout.env,
            **StackSecrets.load(layout.run_dir).env_for("orchestrator", layout.run_dir),
            "GEONAV_ORCHESTRATOR_OWNER_ID": owner,
            **(env or {}),
        }
        self.url = f"http://{layout.host}:{port}"
        self.log = layout.run_dir / f"orchestrator-{owner}.log"
        with open(self.log, "ab") as out:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", MARKER, *argv], env=env, stdout=out, stderr=subprocess.STDOUT
            )
        deadline = time.monotonic() + timeout
        while health(self.url, timeout=0.5)[0] != 200:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise ConfigError(f"replica {owner} did not become healthy: {self.log.read_text()[-1500:]}")
            time.sleep(0.2)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


#: Where the episodes come from, in order: a 2-block world has 6 easy test_unseen episodes.
SPLITS = ("test_unseen", "val_unseen", "val_seen")


async def pick_requests(url: str, s: ScaleSettings) -> list[EpisodeRequest]:
    """The first ``s.episodes`` easy episodes of the world, by split (:data:`SPLITS`) and then id."""
    c = OrchestratorClient(url, timeout=60)
    async with c:
        maps = [m["name"] for m in (await c.maps())["maps"]]
        ids: list[str] = []
        for split in SPLITS:
            found = []
            for name in maps:
                listing = await c.map_episodes(name, split=split, difficulty="easy")
                found += [e["id"] for e in listing["items"]]
            ids += sorted(found)
    if len(ids) < s.episodes:
        raise ConfigError(f"the world has {len(ids)} easy episodes in {', '.join(SPLITS)}, {s.episodes} wanted")
    return [EpisodeRequest(dataset_episode=i, max_steps=s.max_steps, seed=5) for i in ids[: s.episodes]]


def signature(v: EpisodeView) -> tuple[str, bool | None, int | None, float | None]:
    """What must not change with the number of replicas: outcome, steps, final distance."""
    m = v.metrics
    return (v.status.value, m.success if m else None, m.steps if m else None, round(m.ne, 2) if m else None)


async def submit(urls: Sequence[str], requests: Sequence[EpisodeRequest]) -> list[str]:
    clients = [OrchestratorClient(u, timeout=60) for u in urls]
    try:
        return [(await clients[i % len(clients)].submit(r)).id for i, r in enumerate(requests)]
    finally:
        for c in clients:
            await c.aclose()


async def wait_all(url: str, ids: Sequence[str], timeout: float, poll_s: float = 0.5) -> dict[str, EpisodeView]:
    deadline = time.monotonic() + timeout
    views: dict[str, EpisodeView] = {}
    c = OrchestratorClient(url, timeout=60)
    async with c:
        while True:
            for i in ids:
                if i not in views or views[i].status not in DONE:
                    views[i] = await c.episode(i)
            if all(v.status in DONE for v in views.values()):
                return views
            if time.monotonic() > deadline:
                raise TimeoutError(f"{sum(v.status not in DONE for v in views.values())} episodes still running")
            await asyncio.sleep(poll_s)


def stop_main(layout: StackLayout, timeout: float = 30.0) -> None:
    """SIGTERM the stack's own orchestrator and wait until it is gone (it releases nothing it holds)."""
    pid = read_pid(layout.run_dir, "orchestrator")
    assert pid is not None
    os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + timeout
    while pid_alive(pid):
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)
        if time.monotonic() > deadline:
            raise TimeoutError("the orchestrator did not stop")
        time.sleep(0.05)


def start_main(layout: StackLayout, timeout: float = 90.0) -> None:
    spawn(layout, "orchestrator", argv_of(layout, "orchestrator"))
    deadline = time.monotonic() + timeout
    while health(layout.url("orchestrator"), timeout=0.5)[0] != 200:
        if time.monotonic() > deadline:
            raise TimeoutError("the orchestrator did not come back")
        time.sleep(0.2)


def throughput(
    name: str, urls: Sequence[str], requests: Sequence[EpisodeRequest], in_flight: int, timeout: float
) -> dict[str, Any]:
    started = time.monotonic()
    ids = asyncio.run(submit(urls, requests))
    views = asyncio.run(wait_all(urls[-1], ids, timeout))
    wall = time.monotonic() - started
    done = [views[i] for i in ids]
    finished = sum(v.status is EpisodeState.FINISHED for v in done)
    return {
        "config": name,
        "replicas": len(urls),
        "in_flight": in_flight,
        "episodes": len(ids),
        "finished": finished,
        "wall_s": round(wall, 2),
        "episodes_per_min": round(60.0 * finished / wall, 2),
        "_signatures": [signature(v) for v in done],
    }


def held_by(dsn: str, owner: str, ids: Sequence[str]) -> list[str]:
    import psycopg

    with psycopg.connect(dsn) as conn:
        rows = conn.execute(
            "SELECT id FROM episodes WHERE owner = %s AND id = ANY(%s) AND status IN ('queued', 'running')",
            (owner, list(ids)),
        ).fetchall()
    return sorted(r[0] for r in rows)


async def handover(
    layout: StackLayout, survivor: str, dsn: str, requests: Sequence[EpisodeRequest], timeout: float
) -> dict[str, Any]:
    """Phase 3: kill -9 ``orch-a`` once it runs an episode; when each of its episodes steps again."""
    ids = await submit([layout.url("orchestrator"), survivor], requests)
    deadline = time.monotonic() + timeout
    while not (moved := held_by(dsn, "orch-a", ids)):
        if time.monotonic() > deadline:
            raise TimeoutError("orch-a never ran an episode")
        await asyncio.sleep(0.1)
    pid = read_pid(layout.run_dir, "orchestrator")
    assert pid is not None
    os.kill(pid, signal.SIGKILL)
    killed = time.monotonic()
    first_step: dict[str, float] = {}
    no_step: dict[str, str] = {}  # ended on the survivor without a step: why (not a hand-over time)
    c = OrchestratorClient(survivor, timeout=60)
    async with c:
        while len(first_step) + len(no_step) < len(moved):
            for i in moved:
                if i not in first_step and i not in no_step:
                    v = await c.episode(i)
                    if v.attempts >= 2 and v.step >= 1:
                        first_step[i] = time.monotonic() - killed
                    elif v.status in DONE:
                        no_step[i] = f"{v.status.value}: {v.error or '?'}"
            if time.monotonic() > deadline:
                raise TimeoutError(f"taken over so far: {first_step} of {moved}")
            await asyncio.sleep(0.1)
    views = await wait_all(survivor, ids, max(10.0, deadline - time.monotonic()))
    done_s = time.monotonic() - killed
    return {
        "taken_over": len(moved),
        "episodes": len(ids),
        "finished": sum(v.status is EpisodeState.FINISHED for v in views.values()),
        "first_step_after_kill_s": sorted(round(t, 2) for t in first_step.values()),
        "handover_s": round(max(first_step.values()), 2) if first_step and not no_step else None,
        "ended_without_a_step": no_step,
        "all_done_after_kill_s": round(done_s, 2),
        "attempts": {i: views[i].attempts for i in moved},
        "_signatures": [signature(views[i]) for i in ids],
    }


def run(s: ScaleSettings, run_dir: Path, data_dir: Path, *, timeout: float = 600.0) -> dict[str, Any]:
    """The three phases on one stack and one database; the results file's content."""
    from services.bench.navbench import NavPlan, ensure_world

    world = ensure_world(NavPlan(world=Path(".geonav/bench/worlds") / f"seed{s.seed}-b{s.blocks}", seed=s.seed))
    load_before = [round(v, 2) for v in os.getloadavg()]
    started = time.monotonic()
    with pgcluster.throwaway_cluster() as pg:
        dsn = pg.dsn()
        env = {
            "GEONAV_ORCHESTRATOR_DATABASE_URL": dsn,
            "GEONAV_ORCHESTRATOR_OWNER_ID": "orch-a",
            "GEONAV_ORCHESTRATOR_LEASE_S": str(s.lease_s),
            "GEONAV_ORCHESTRATOR_CLAIM_POLL_S": str(s.claim_poll_s),
        }
        opts = stackrun.StackOptions(
            run_dir=run_dir, data_dir=data_dir, workers=s.workers, parallel=s.parallel, timeout=300, extra_env=env
        )
        with stackrun.running(world, opts) as layout:
            requests = asyncio.run(pick_requests(layout.url("orchestrator"), s))
            p = s.parallel
            one = throughput("1 replica", [layout.url("orchestrator")], requests, p, timeout)
            stop_main(layout)
            c = Replica(
                layout, "orch-c", stackrun.free_block(1), env={"GEONAV_ORCHESTRATOR_PARALLEL_EPISODES": str(2 * p)}
            )
            try:
                wide = throughput("1 replica, twice the episodes in flight", [c.url], requests, 2 * p, timeout)
            finally:
                c.stop()
            start_main(layout)
            b = Replica(layout, "orch-b", stackrun.free_block(1))
            try:
                two = throughput("2 replicas", [layout.url("orchestrator"), b.url], requests, 2 * p, timeout)
                moved = asyncio.run(handover(layout, b.url, dsn, requests, timeout))
            finally:
                b.stop()
    baseline = one.pop("_signatures")
    for phase in (wide, two, moved):
        sig = phase.pop("_signatures")
        phase["same_as_1_replica"] = sum(a == b for a, b in zip(sig, baseline, strict=True))
    return {
        "machine": machine.describe(),
        "load_before": load_before,
        "load_after": [round(v, 2) for v in os.getloadavg()],
        "wall_s": round(time.monotonic() - started, 1),
        "settings": asdict(s),
        "world": f"seed {s.seed}, {s.blocks} blocks, easy episodes of {', '.join(SPLITS)} in that order",
        "throughput": [one, wide, two],
        "speedup_2_over_1": _ratio(two, one),
        "speedup_2_over_1_wide": _ratio(two, wide),
        "handover": moved,
    }


def _ratio(a: dict[str, Any], b: dict[str, Any]) -> float | None:
    return round(a["episodes_per_min"] / b["episodes_per_min"], 2) if b["episodes_per_min"] else None
