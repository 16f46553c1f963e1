"""Two orchestrator replicas on one PostgreSQL database, in front of one real stack.

Issue 21's first proof: episodes accepted by either replica are run by exactly one of them (a
row-locked lease), an Idempotency-Key holds across replicas, either replica answers for and streams
the other's episodes, and when one replica is killed (-9) mid-run its episodes are taken over by
the other once their lease runs out, re-run from the start with the same result as undisturbed.
"""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import httpx
import psycopg
import pytest

from services.cli.stack import MARKER, health
from services.cli.stack_secrets import StackSecrets
from shared.clients.orchestrator import OrchestratorClient
from shared.schemas import EpisodeRequest, EpisodeState
from tests.support import stack as harness
from tests.support.postgres import throwaway_cluster, unavailable_reason
from tests.support.procs import REPO, free_port

pytestmark = [pytest.mark.integration, pytest.mark.slow]

LEASE_S = 3.0
REPLICA_ENV = {"GEONAV_ORCHESTRATOR_LEASE_S": str(LEASE_S), "GEONAV_ORCHESTRATOR_CLAIM_POLL_S": "0.2"}


@pytest.fixture(scope="module")
def dsn() -> Iterator[str]:
    if (why := unavailable_reason()) is not None:
        pytest.skip(why)
    with throwaway_cluster() as cluster:
        yield cluster.dsn()


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory, dsn: str) -> Iterator[harness.StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    env = {**REPLICA_ENV, "GEONAV_ORCHESTRATOR_DATABASE_URL": dsn, "GEONAV_ORCHESTRATOR_OWNER_ID": "orch-a"}
    with harness.running(tmp_path_factory.mktemp("replicas"), workers=2, world_dir=world, env=env) as h:
        yield h


class Replica:
    """A second orchestrator: the first one's argv on its own port, under its own owner name."""

    def __init__(self, stack: harness.StackHarness, owner: str, env: dict[str, str] | None = None) -> None:
        self.port = free_port()
        argv = stack.argv("orchestrator")
        i = argv.index("--port")
        argv[i + 1] = str(self.port)
        env = {
            **os.environ,
            **stack.layout.env,
            **StackSecrets.load(stack.run_dir).env_for("orchestrator", stack.run_dir),
            "GEONAV_ORCHESTRATOR_OWNER_ID": owner,
            **(env or {}),
        }
        self.log = stack.run_dir / f"orchestrator-{owner}.log"
        with open(self.log, "ab") as out:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", MARKER, *argv], cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT
            )
        deadline = time.monotonic() + 60
        while health(self.url, timeout=0.5)[0] != 200:
            assert self.proc.poll() is None, self.log.read_text()[-3000:]
            assert time.monotonic() < deadline, "second replica not healthy"
            time.sleep(0.1)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def stop(self, wait_s: float = 10.0) -> int:
        """SIGTERM (a graceful stop), -9 only if it has not exited after ``wait_s``; the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(wait_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        return self.proc.wait()


@pytest.fixture(scope="module")
def replica_b(stack: harness.StackHarness) -> Iterator[Replica]:
    b = Replica(stack, "orch-b")
    try:
        yield b
    finally:
        b.stop()


@pytest.fixture(scope="module")
def requests(stack: harness.StackHarness) -> list[EpisodeRequest]:
    async def main() -> list[str]:
        async with stack.api() as client:
            listing = await client.map_episodes("synthetic_block_1", split="test_unseen", difficulty="easy")
        return sorted(e["id"] for e in listing["items"])[:4]

    ids = asyncio.run(main())
    return [EpisodeRequest(dataset_episode=i, max_steps=25, seed=5) for i in ids]


def rows(dsn: str, ids: list[str]) -> dict[str, tuple[str | None, str, int]]:
    """Owner, status and attempts of each episode, read straight from the database."""
    with psycopg.connect(dsn) as conn:
        found = conn.execute("SELECT id, owner, status, attempts FROM episodes WHERE id = ANY(%s)", (ids,)).fetchall()
    return {r[0]: (r[1], r[2], r[3]) for r in found}


def owners(dsn: str, ids: list[str]) -> dict[str, str | None]:
    with psycopg.connect(dsn) as conn:
        rows = conn.execute("SELECT id, owner FROM episodes WHERE id = ANY(%s)", (ids,)).fetchall()
    return {r[0]: r[1] for r in rows}


def test_two_replicas_share_the_work_and_one_takes_over_when_the_other_dies(stack, replica_b, requests, dsn):
    seen_owner: dict[str, set[str]] = {}

    def note_owners(ids: list[str]) -> None:
        for eid, who in owners(dsn, ids).items():
            if who:
                seen_owner.setdefault(eid, set()).add(who)

    async def phase(kill_a: bool) -> tuple[list[harness.Outcome], dict[str, float]]:
        async with stack.api() as a, OrchestratorClient(replica_b.url, timeout=30) as b:
            # half of the runs accepted by each replica; either may run any of them
            ids = [(await (a if i % 2 == 0 else b).submit(r)).id for i, r in enumerate(requests * 2)]
            fired: dict[str, float] = {}

            def trigger(views: dict[str, object]) -> bool:
                note_owners(ids)
                held = owners(dsn, ids)
                running = [e for e, v in views.items() if v.status is EpisodeState.RUNNING]
                running_a = [e for e in running if held.get(e) == "orch-a"]
                if not kill_a or not running_a:
                    return not kill_a
                fired["at"] = time.monotonic()
                stack.kill("orchestrator")  # -9: no lease is handed back
                return True

            views = await harness.wait_done(b, ids, trigger=trigger, timeout=300)
            fired["done"] = time.monotonic()
            note_owners(ids)
            return [await harness.outcome(b, views[e]) for e in ids], fired

    undisturbed, _ = asyncio.run(phase(kill_a=False))
    ran_by = {who for eid in (o.episode_id for o in undisturbed) for who in seen_owner.get(eid, set())}
    assert ran_by == {"orch-a", "orch-b"}, f"both replicas should run episodes: {seen_owner}"
    argv = stack.argv("orchestrator")
    disturbed, fired = asyncio.run(phase(kill_a=True))
    results = [o.result for o in undisturbed]
    assert [o.view.status for o in disturbed] == [EpisodeState.FINISHED] * len(disturbed)
    assert [o.result for o in disturbed] == results, "a taken-over episode ended differently"
    moved = [o for o in disturbed if o.view.attempts == 2]
    assert moved, "no episode of the killed replica was taken over"
    # held by orch-a when it died, run again (attempt 2) by the only replica left
    assert all("orch-a" in seen_owner.get(o.episode_id, set()) for o in moved), [
        (o.episode_id, o.view.attempts, seen_owner.get(o.episode_id)) for o in disturbed
    ]
    print(f"\n{len(moved)} episode(s) taken over; all done {fired['done'] - fired['at']:.1f} s after the kill")
    stack.restart("orchestrator", argv)  # the module's stack is whole again for the next test


def test_idempotency_and_reads_hold_across_replicas(stack, replica_b, requests):
    async def main() -> None:
        async with stack.api() as a:
            b = OrchestratorClient(replica_b.url, timeout=30)
            try:
                key = f"replicas-{time.time_ns()}"
                first = await a.submit(requests[0], idempotency_key=key)
                again = await b.submit(requests[0], idempotency_key=key)
                assert again.id == first.id
                views = await harness.wait_done(b, [first.id], timeout=120)
                assert views[first.id].status is EpisodeState.FINISHED
                assert (await a.episode(first.id)).metrics == views[first.id].metrics
            finally:
                await b.aclose()
            # the event stream ends with eof from a replica that did not necessarily run it
            text = httpx.get(f"{replica_b.url}/v1/episodes/{first.id}/events", timeout=30).text
            assert "event: eof" in text and '"status":"finished"' in text

    asyncio.run(main())


def test_a_replica_that_stops_gracefully_hands_its_episodes_over_at_once(stack, requests, dsn):
    """Issue 21: SIGTERM (a rolling update) hands the unfinished episodes back. The stopping replica's
    leases last ten minutes here, so only the hand-back lets another replica take them during the test."""
    c = Replica(stack, "orch-c", env={"GEONAV_ORCHESTRATOR_LEASE_S": "600"})
    at_stop: dict[str, tuple[str | None, str, int]] = {}
    after_stop: dict[str, tuple[str | None, str, int]] = {}

    async def main() -> list[harness.Outcome]:
        async with stack.api() as a:
            ids = [(await a.submit(r)).id for r in requests * 2]

            def trigger(views: dict[str, object]) -> bool:
                now = rows(dsn, ids)
                early = [e for e, (who, status, _) in now.items() if who == "orch-c" and status == "running"]
                if not any(getattr(views.get(e), "step", 99) <= 5 for e in early):
                    return False  # stop c while a run of its own has most of its steps ahead
                at_stop.update(now)
                # uvicorn ends a graceful stop by re-raising the SIGTERM it handled: -15, not -9
                assert c.stop(wait_s=60) in (0, -signal.SIGTERM), c.log.read_text()[-3000:]
                after_stop.update(rows(dsn, ids))
                return True

            views = await harness.wait_done(a, ids, trigger=trigger, timeout=300)
            return [await harness.outcome(a, views[e]) for e in ids]

    try:
        done = asyncio.run(main())
    finally:
        c.stop()
    # the moment c exited it held nothing unfinished: every such episode was handed back (owner NULL)
    # or already claimed again by a replica still running
    still_c = [e for e, (who, status, _) in after_stop.items() if who == "orch-c" and status in ("queued", "running")]
    assert still_c == [], (still_c, at_stop, after_stop)
    moved = [o for o in done if at_stop[o.episode_id][0] == "orch-c" and at_stop[o.episode_id][1] == "running"]
    moved = [o for o in moved if o.view.attempts == at_stop[o.episode_id][2] + 1]
    assert moved, ("no run of orch-c was re-run elsewhere", at_stop, after_stop)
    assert all(rows(dsn, [o.episode_id])[o.episode_id][0] != "orch-c" for o in moved)
    assert [o.view.status for o in done] == [EpisodeState.FINISHED] * len(done)
    n = len(requests)
    assert [o.result for o in done[:n]] == [o.result for o in done[n:]], "a handed-over run ended differently"
