"""Process faults on a real stack: every disturbed run must equal the undisturbed run of the same episodes.

One stack (router, five services, two perception workers) serves the whole module. A baseline runs
three easy episodes undisturbed; each test then runs the same episodes (same seeds) again while it
kills, hangs or restarts one process, and compares every run's metrics (NE, SR, OSR, SPL, path
length, steps, the distance after every step) and executed actions with the baseline. Memory's
summary proves no frame was lost or applied twice: one pose per step, start included, and the last
applied step is the episode's last step.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import signal
import time
from collections.abc import Callable, Iterator

import httpx
import pytest

from services.cli.stack import HTTP_ORDER, health, spawn
from shared.schemas import Action, EpisodeRequest, EpisodeState, EpisodeView
from tests.support import stack as harness
from tests.support.stack import Outcome, StackHarness, when_any_at_step

pytestmark = [pytest.mark.integration, pytest.mark.slow]

MAX_STEPS = 25
SETTLE_S = 0.3  # longer than a reply already sent takes to arrive, shorter than the lease
ACTIONS = {a.value for a in Action}


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    with harness.running(tmp_path_factory.mktemp("faults"), workers=2, world_dir=world) as h:
        yield h


@pytest.fixture(autouse=True)
def healthy_after(stack: StackHarness) -> Iterator[None]:
    """Each test starts from, and hands back, a whole stack: every service ready, both workers usable."""
    yield
    for name in stack.names():
        assert stack.alive(name), f"{name} is not running after the test:\n{stack.log(name)[-2000:]}"
    stack.wait_healthy(timeout=60)
    stack.wait_workers(stack.layout.workers, timeout=60)


def run(stack: StackHarness, requests: list[EpisodeRequest], **kw: object) -> list[Outcome]:
    async def main() -> list[Outcome]:
        async with stack.api() as client:
            return await harness.run_episodes(client, requests, **kw)  # type: ignore[arg-type,attr-defined]

    return asyncio.run(main())


@pytest.fixture(scope="module")
def requests(stack: StackHarness) -> list[EpisodeRequest]:
    async def main() -> list[str]:
        async with stack.api() as client:
            listing = await client.map_episodes("synthetic_block_1", split="test_unseen", difficulty="easy")
        return sorted(e["id"] for e in listing["items"])[:3]

    ids = asyncio.run(main())
    assert len(ids) == 3
    return [EpisodeRequest(dataset_episode=i, max_steps=MAX_STEPS, seed=5) for i in ids]


@pytest.fixture(scope="module")
def baseline(stack: StackHarness, requests: list[EpisodeRequest]) -> dict[str, dict[str, object]]:
    outcomes = run(stack, requests)
    for o in outcomes:
        check_run(stack, o)
    return {str(r.dataset_episode): o.result for r, o in zip(requests, outcomes, strict=True)}


def check_run(stack: StackHarness, o: Outcome) -> None:
    """Finished, every executed action in the action space, every step applied exactly once."""
    assert o.view.status is EpisodeState.FINISHED, (o.episode_id, o.view.error)
    m = o.view.metrics
    assert m is not None and m.steps >= 1
    assert o.steps == tuple(range(m.steps + 1)), f"{o.episode_id}: trajectory steps {o.steps}"
    assert set(o.actions) <= ACTIONS
    assert o.trace_kinds.count("end") == 1
    summary = harness.memory_summary(stack, o.episode_id)
    assert summary["last_applied_step"] == m.steps and summary["next_step"] == m.steps + 1, summary
    assert summary["poses"] == m.steps + 1, f"{o.episode_id}: {summary['poses']} poses for {m.steps} steps"
    assert summary["buffered_steps"] == []


def same_as_baseline(
    stack: StackHarness, baseline: dict[str, dict[str, object]], requests: list[EpisodeRequest], outs: list[Outcome]
) -> None:
    for req, o in zip(requests, outs, strict=True):
        check_run(stack, o)
        assert o.result == baseline[str(req.dataset_episode)], f"{req.dataset_episode} differs under the fault"


def applied_batches(stack: StackHarness) -> float:
    return stack.metric("memory", "memory_batches_total", outcome="applied")


def test_kill_9_of_one_of_two_workers_mid_run(stack, requests, baseline):
    before = applied_batches(stack)
    moved_before = stack.metric("perception", "perception_redispatches_total")
    killed: dict[str, object] = {}

    def kill_w0_busy() -> None:
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not stack.workers()["w0"]["inflight"]:
            time.sleep(0.005)  # strike while a frame is in flight at w0, if one comes along
        killed["inflight"] = stack.workers()["w0"]["inflight"]
        killed["argv"] = stack.kill("worker-w0")

    outs = run(stack, requests, trigger=when_any_at_step(3, kill_w0_busy))
    same_as_baseline(stack, baseline, requests, outs)
    # every frame of every step applied exactly once: no loss, no double application
    assert applied_batches(stack) - before == sum(o.view.metrics.steps + 1 for o in outs if o.view.metrics)
    moved = stack.metric("perception", "perception_redispatches_total") - moved_before
    print(f"\nworker kill: {killed['inflight']} frame(s) in flight at w0, {moved:.0f} re-dispatched")
    stack.restart("worker-w0", killed["argv"])  # type: ignore[arg-type]


def test_sigstop_of_a_worker_is_detected_within_the_lease_and_its_frames_move(stack, requests, baseline):
    lease_s = int(stack.layout.env["GEONAV_ZENOH_LEASE_MS"]) / 1000
    seen: dict[str, float] = {}
    moved_before = stack.metric("perception", "perception_redispatches_total")

    def hang_w1() -> None:
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not stack.workers()["w1"]["inflight"]:
            time.sleep(0.005)
        stack.signal("worker-w1", signal.SIGSTOP)
        t0 = time.monotonic()
        stuck = 0
        while (w1 := stack.workers().get("w1")) is not None and w1["usable"]:
            # a reply w1 sent just before the signal can still be on its way: only a frame still held
            # well after the signal is one the frozen process really holds
            if time.monotonic() - t0 > SETTLE_S:
                stuck = max(stuck, int(w1["inflight"]))  # type: ignore[call-overload]
            assert time.monotonic() - t0 < 10 * lease_s + 5, "a hung worker was never noticed"
            time.sleep(0.01)
        seen["detected_s"] = time.monotonic() - t0
        seen["stuck"] = stuck

    try:
        outs = run(stack, requests, trigger=when_any_at_step(3, hang_w1))
    finally:
        stack.signal("worker-w1", signal.SIGCONT)
    same_as_baseline(stack, baseline, requests, outs)
    # moved on the lost token (worker_lost) or on the job timeout (no_reply), whichever fires first
    lost = stack.metric("perception", "perception_redispatches_total") - moved_before
    print(f"\nhung worker noticed after {seen['detected_s']:.2f}s (lease {lease_s:.1f}s), {lost:.0f} frame(s) moved")
    # the bound that can be asserted without flakiness on a loaded 2-core box: a few leases
    assert seen["detected_s"] <= 5 * lease_s + 2
    if seen["stuck"]:  # a frame was held by the frozen worker: it must have gone elsewhere
        assert lost >= 1
    stack.wait_workers(["w1"], timeout=30)  # the worker comes back by itself after SIGCONT


def test_kill_9_of_memory_mid_episode_then_restart(stack, requests, baseline):
    timing: dict[str, float] = {}
    listing: dict[str, object] = {}

    def kill_and_restart_memory() -> None:
        listing["before"] = _memory_episodes(stack)
        argv = stack.kill("memory")
        timing["restart_s"] = stack.restart("memory", argv)
        listing["loaded"] = stack.metric("memory", "memory_episodes")
        listing["after"] = _memory_episodes(stack)

    outs = run(stack, requests, trigger=when_any_at_step(4, kill_and_restart_memory))
    same_as_baseline(stack, baseline, requests, outs)
    assert listing["after"] == listing["before"], "memory lost episodes across kill -9"
    # Ready before rebuilding its history: only the running episodes can have been rebuilt yet
    # (rebuilding every stored episode first made the restart grow by ~1 s per episode ever run).
    assert listing["loaded"] <= len(requests) < len(listing["before"])  # type: ignore[operator,arg-type]
    print(
        f"\nmemory back in {timing['restart_s']:.2f}s with {len(listing['before'])} stored episodes "  # type: ignore[arg-type]
        f"({listing['loaded']:.0f} rebuilt at ready time)"
    )


def _memory_episodes(stack: StackHarness) -> list[str]:
    return sorted(httpx.get(f"{stack.layout.url('memory')}/v1/episodes", headers=stack.internal, timeout=10).json())


def test_kill_9_of_the_orchestrator_with_episodes_queued_and_running(stack, requests, baseline):
    """6 runs (each episode twice) on 4 runners: 2 queued, 4 running when the orchestrator dies."""
    runs = [*requests, *requests]
    keys = [f"faults-orch-{i}-{time.time_ns()}" for i in range(len(runs))]
    state: dict[str, object] = {}

    async def main() -> tuple[list[str], list[str], dict[str, object]]:
        async with stack.api() as client:
            before = await _all_ids(client)
            ids = await harness.submit(client, runs, keys)

            def kill_with_queue(views: dict[str, EpisodeView]) -> bool:
                vs = list(views.values())
                queued = [v for v in vs if v.status is EpisodeState.QUEUED]
                running = [v for v in vs if v.status is EpisodeState.RUNNING and v.step >= 3]
                if len(vs) < len(ids) or not queued or not running:
                    return False
                state["queued"], state["running"] = len(queued), len(running)
                argv = stack.kill("orchestrator")
                state["restart_s"] = stack.restart("orchestrator", argv)
                return True

            views = await harness.wait_done(client, ids, trigger=kill_with_queue, timeout=300)
            # a client that lost the 202s submits again with the same keys: the same ids come back
            again = await harness.submit(client, runs, keys)
            after = await _all_ids(client)
            outs = {eid: await harness.outcome(client, views[eid]) for eid in ids}
            state["outs"] = outs
            state["again"] = again
            return ids, [i for i in after if i not in before], state

    ids, new_ids, state = asyncio.run(main())
    assert state["again"] == ids, "a replayed Idempotency-Key created a new episode"
    assert sorted(new_ids) == sorted(ids), "episodes were lost or duplicated across the restart"
    outs: dict[str, Outcome] = state["outs"]  # type: ignore[assignment]
    same_as_baseline(stack, baseline, runs, [outs[i] for i in ids])
    attempts = sorted(o.view.attempts for o in outs.values())
    assert attempts[0] == 1 and attempts[-1] == 2  # queued ones ran once, interrupted ones were re-run
    print(
        f"\norchestrator killed with {state['queued']} queued and {state['running']} running; "
        f"back in {state['restart_s']:.2f}s; attempts per run {attempts}"
    )


async def _all_ids(client) -> list[str]:
    ids: list[str] = []
    cursor = None
    while True:
        page = await client.episodes(limit=500, cursor=cursor)
        ids += [v.id for v in page.items]
        if page.next_cursor is None:
            return ids
        cursor = page.next_cursor


def test_router_restart_services_reconnect_by_themselves(stack, requests, baseline):
    timing: dict[str, float] = {}

    def restart_router() -> None:
        argv = stack.kill("router")
        t0 = time.monotonic()
        while any(health(stack.layout.url(n), timeout=0.5)[0] == 200 for n in HTTP_ORDER):
            if time.monotonic() - t0 > 15:  # every service notices a lost router within a few leases
                break
            time.sleep(0.05)
        timing["noticed_s"] = time.monotonic() - t0
        t1 = time.monotonic()
        stack.restart("router", argv)
        stack.wait_healthy(timeout=60)
        stack.wait_workers(stack.layout.workers, timeout=60)
        timing["reconnect_s"] = time.monotonic() - t1

    outs = run(stack, requests, trigger=when_any_at_step(4, restart_router))
    same_as_baseline(stack, baseline, requests, outs)
    print(
        f"\nrouter down: lost by every service after {timing['noticed_s']:.2f}s; after its restart every "
        f"service ready and both workers usable in {timing['reconnect_s']:.2f}s"
    )
    assert timing["reconnect_s"] < 30


#: A lost frame gets two tries of 3 s here, so a memory down for 9 s outlasts every retry.
PATIENT = {"GEONAV_ORCHESTRATOR_STEP_RETRIES": "1", "GEONAV_ORCHESTRATOR_DEPENDENCY_RETRY_S": "40"}
RETRY_BUDGET_S = 2 * 3.0


@contextlib.contextmanager
def orchestrator_env(stack: StackHarness, env: dict[str, str]) -> Iterator[None]:
    """Run the orchestrator with ``env`` added for one test (between runs: nothing is running), then as before."""
    argv = stack.kill("orchestrator")
    spawn(dataclasses.replace(stack.layout, env={**stack.layout.env, **env}), "orchestrator", argv)
    stack.wait_healthy(["orchestrator"], timeout=60)
    try:
        yield
    finally:
        stack.kill("orchestrator")
        stack.restart("orchestrator", argv)


def _view(stack: StackHarness, episode_id: str) -> EpisodeView:
    return EpisodeView.model_validate_json(httpx.get(f"{stack.url}/v1/episodes/{episode_id}", timeout=10).content)


def _holds(stack: StackHarness, episode_id: str) -> list[dict[str, object]]:
    trace = httpx.get(f"{stack.url}/v1/episodes/{episode_id}/trace", timeout=10).json()
    return [e["data"] for e in trace["entries"] if e["kind"] == "hold" and e["data"].get("on") == "memory"]


def _at_step(step: int, fault: Callable[[dict[str, EpisodeView]], None]) -> harness.Trigger:
    def trigger(views: dict[str, EpisodeView]) -> bool:
        if any(v.status is EpisodeState.RUNNING and v.step >= step for v in views.values()):
            fault(views)
            return True
        return False

    return trigger


def test_memory_down_for_longer_than_every_retry_then_restarted_resumes(stack, requests, baseline):
    """kill -9 of memory, kept down past every retry a lost frame gets: the waiting steps spend none,
    say in the trace that they wait for memory (the episode's step stays the last applied one), and
    resume once memory is back, with the undisturbed result."""
    seen: dict[str, object] = {}

    def outage(views: dict[str, EpisodeView]) -> None:
        running = [eid for eid, v in views.items() if v.status is EpisodeState.RUNNING]
        argv = stack.kill("memory")
        t0 = time.monotonic()
        try:
            # The outage is deliberately longer than every retry of a lost frame (what failed the run
            # before); meanwhile the first step seen waiting is compared with its episode's live view.
            while time.monotonic() - t0 < RETRY_BUDGET_S + 3.0:
                if "hold_step" not in seen:
                    for eid in running:
                        if holds := _holds(stack, eid):
                            seen["view_step"], seen["hold_step"] = _view(stack, eid).step, holds[0]["step"]
                            break
                time.sleep(0.1)
            seen["down_s"] = time.monotonic() - t0
        finally:
            seen["restart_s"] = stack.restart("memory", argv)

    with orchestrator_env(stack, PATIENT):
        outs = run(stack, requests, trigger=_at_step(4, outage))
        holds = {o.episode_id: _holds(stack, o.episode_id) for o in outs}
    same_as_baseline(stack, baseline, requests, outs)
    assert "hold_step" in seen, "no step reported waiting for memory"
    assert seen["view_step"] == seen["hold_step"], seen  # the live view shows the last applied step
    waited = [h for hs in holds.values() for h in hs]
    assert any(h["resumed"] for h in waited), holds
    for hs in holds.values():  # every wait that began ended with memory back
        assert [h["resumed"] for h in hs] == [False, True] * (len(hs) // 2), hs
    print(
        f"\nmemory down {seen['down_s']:.1f}s (retries of a lost frame: {RETRY_BUDGET_S:.0f}s), back in "
        f"{seen['restart_s']:.2f}s; {len(waited) // 2} step wait(s) resumed, longest "
        f"{max(float(h['waited_s']) for h in waited):.1f}s"  # type: ignore[arg-type]
    )


def test_memory_down_for_longer_than_the_wait_fails_the_episode_at_its_real_step(stack, requests):
    """The wait is bounded (dependency_retry_s): past it the episode fails, and its recorded step is
    the last step it flew and applied (it read 1 after a failure at step 4 before)."""
    env = {**PATIENT, "GEONAV_ORCHESTRATOR_DEPENDENCY_RETRY_S": "3"}

    def outage(views: dict[str, EpisodeView]) -> None:
        argv = stack.kill("memory")
        eid = next(iter(views))
        deadline = time.monotonic() + 60
        try:
            while _view(stack, eid).status is EpisodeState.RUNNING:
                assert time.monotonic() < deadline, "the wait for a memory that stays down never ended"
                time.sleep(0.1)
        finally:
            stack.restart("memory", argv)

    with orchestrator_env(stack, env):
        outs = run(stack, requests[:1], trigger=_at_step(4, outage))
    view = outs[0].view
    assert view.status is EpisodeState.FAILED and "memory" in (view.error or ""), view.error
    assert view.step == outs[0].steps[-1] >= 4, (view.step, outs[0].steps)
    assert list(view.pose or ()) == pytest.approx(_last_pose(stack, view.id)), view.pose
    print(f"\nmemory down past the wait: failed at step {view.step} ({view.error})")


def _last_pose(stack: StackHarness, episode_id: str) -> list[float]:
    points = httpx.get(f"{stack.url}/v1/episodes/{episode_id}/trajectory", timeout=10).json()["points"]
    return [float(v) for v in points[-1]["pose"]]


def test_no_error_lines_in_any_log(stack):
    """Faults are expected: warnings say what happened, nothing logs an ERROR or a traceback."""
    assert stack.error_lines() == {}
