"""Least-loaded selection, breakers in selection, membership, per-episode ordering."""

from __future__ import annotations

import asyncio

import pytest

from services.perception.breaker import BreakerPolicy
from services.perception.pool import WorkerPool
from services.perception.sequencer import FrameJob, Sequencer
from shared.schemas.detection import DetectionBatch
from shared.schemas.observation import Envelope, ObservationHeader

pytestmark = pytest.mark.anyio


async def _task() -> asyncio.Task[None]:
    return asyncio.get_running_loop().create_task(asyncio.sleep(10))


async def test_least_loaded_then_fewest_processed_then_id():
    pool = WorkerPool(max_inflight=2)
    for w in ("b", "a", "c"):
        pool.add(w)
    assert pool.pick().worker_id == "a"
    pool.workers["a"].inflight[1] = await _task()
    assert pool.pick().worker_id == "b"
    pool.workers["b"].inflight[2] = await _task()
    pool.workers["c"].processed = 5
    pool.workers["c"].inflight[3] = await _task()
    pool.workers["a"].processed = 1
    assert pool.pick().worker_id == "b"  # all have one in flight; b processed fewest
    for w in ("a", "b", "c"):
        pool.workers[w].inflight[10 + ord(w)] = await _task()
    assert pool.pick() is None  # everyone at capacity
    lost = pool.remove("a")
    assert sorted(lost) == [1, 10 + ord("a")]
    await asyncio.sleep(0)
    assert "a" not in pool.workers
    for w in pool.workers.values():
        for t in w.inflight.values():
            t.cancel()


async def test_unusable_until_the_token_returns_or_a_snapshot_lists_it():
    pool = WorkerPool(max_inflight=1)
    pool.add("w")
    pool.mark_unusable("w")
    assert pool.pick() is None and pool.usable_count() == 0
    pool.restore_listed(["w"], cool_down_s=60.0)
    assert pool.pick() is None  # not cooled down yet
    pool.restore_listed(["w"], cool_down_s=0.0)
    assert pool.pick().worker_id == "w"
    pool.mark_unusable("w")
    pool.add("w")  # the token appeared again
    assert pool.usable_count() == 1


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _pool(clock: FakeClock, *ids: str, max_inflight: int = 2) -> WorkerPool:
    pool = WorkerPool(max_inflight, BreakerPolicy(threshold=2, backoff_s=1.0, max_backoff_s=8.0), clock)
    for w in ids:
        pool.add(w)
    return pool


async def test_a_retry_avoids_the_workers_that_failed_the_frame_even_when_they_are_idle():
    pool = _pool(FakeClock(), "a", "b", "c")
    assert pool.pick(avoid={"a"}).worker_id == "b"
    assert pool.pick(avoid={"a", "b"}).worker_id == "c"
    pool.workers["c"].inflight[1] = await _task()
    pool.workers["c"].inflight[2] = await _task()
    assert pool.pick(avoid={"a", "b"}) is None  # c is busy: wait for it rather than go back to a or b
    assert pool.has_capacity()  # other frames may still use a and b meanwhile
    pool.workers["c"].breaker.failure(1)
    pool.workers["c"].breaker.failure(2)  # c quarantined: a and b are all there is
    assert pool.pick(avoid={"a", "b"}).worker_id == "a"
    for t in pool.workers["c"].inflight.values():
        t.cancel()


def test_a_worker_with_a_failure_streak_is_not_preferred_though_it_looks_least_loaded():
    pool = _pool(FakeClock(), "a", "b")
    pool.workers["b"].processed = 50
    pool.workers["a"].breaker.failure(1)  # one error reply, instantly: nothing in flight, nothing processed
    pool.workers["a"].failures = 1
    assert pool.pick().worker_id == "b"
    pool.workers["a"].breaker.success()
    assert pool.pick().worker_id == "a"


def test_failures_count_as_answered_for_the_tie_break():
    pool = _pool(FakeClock(), "a", "b")
    pool.workers["a"].failures, pool.workers["b"].processed = 3, 2
    assert pool.pick().worker_id == "b"


def test_quarantine_then_one_trial_with_priority_then_back_in_rotation():
    clock = FakeClock()
    pool = _pool(clock, "a", "b")
    rogue = pool.workers["a"]
    rogue.breaker.failure(1)
    rogue.breaker.failure(2)
    assert pool.quarantined() == ["a"] and pool.pick().worker_id == "b"
    assert pool.next_trial_in() == 1.0
    assert pool.statuses()[0].breaker == "open" and pool.statuses()[0].retry_in_s == 1.0
    clock.now = 1.0
    assert pool.next_trial_in() is None  # half-open now: nothing left to wake up for
    assert pool.pick().worker_id == "a" and pool.statuses()[0].breaker == "half_open"  # the trial goes first
    rogue.breaker.dispatched(3)
    assert pool.pick().worker_id == "b"  # only one trial
    rogue.breaker.success()
    assert pool.quarantined() == [] and pool.statuses()[0].breaker == "closed"


async def test_a_breaker_outlives_a_leave_and_rejoin_but_a_clean_worker_leaves_no_trace():
    clock = FakeClock()
    pool = _pool(clock, "a", "b")
    pool.workers["a"].breaker.failure(1)
    pool.workers["a"].breaker.failure(2)
    clock.now = 1.0
    pool.workers["a"].breaker.dispatched(7)
    pool.workers["a"].inflight[7] = await _task()
    assert pool.remove("a") == [7]
    assert "a" in pool.breakers and pool.breakers["a"].trial is None  # the trial died with the worker
    pool.remove("b")
    assert "b" not in pool.breakers
    pool.add("a")  # re-declaring the token does not clear the record
    assert pool.quarantined() == ["a"] and pool.workers["a"].breaker.trips == 1


def test_records_of_workers_that_left_are_bounded_oldest_first(monkeypatch):
    monkeypatch.setattr("services.perception.pool.MAX_REMEMBERED", 3)
    pool = _pool(FakeClock(), "live")
    for wid in ("gone1", "gone2", "gone3"):
        pool.add(wid)
        pool.workers[wid].breaker.failure(1)  # a record worth keeping
        pool.remove(wid)
    assert list(pool.breakers) == ["live", "gone2", "gone3"]  # a live worker's breaker is never dropped


def test_an_unusable_worker_gets_no_trial():
    clock = FakeClock()
    pool = _pool(clock, "a")
    pool.workers["a"].breaker.failure(1)
    pool.workers["a"].breaker.failure(2)
    pool.mark_unusable("a")
    clock.now = 5.0
    assert pool.pick() is None and not pool.has_capacity()


def _job(i: int, ep: str, step: int) -> FrameJob:
    header = ObservationHeader(episode_id=ep, step=step, pose=(0, 0, 50, 0), ground_level=0, image_size=32)
    return FrameJob(i, header, Envelope(episode_id=ep, step=step), b"", ())


def _done(job: FrameJob) -> FrameJob:
    h = job.header
    job.result = DetectionBatch(episode_id=h.episode_id, step=h.step, pose=h.pose, ground_level=0, image_size=32)
    return job


def test_results_are_released_in_arrival_order_per_episode():
    seq = Sequencer()
    a0, a1, b0, a2 = _job(1, "a", 0), _job(2, "a", 1), _job(3, "b", 0), _job(4, "a", 1)  # a/1 arrives twice
    for j in (a0, a1, b0, a2):
        seq.admit(j)
    assert seq.complete(_done(a1)) == []  # waits for a/0
    assert seq.complete(_done(b0)) == [b0]  # other episodes are independent
    assert seq.complete(_done(a0)) == [a0, a1]
    assert seq.waiting() == 1
    assert seq.complete(_done(a2)) == [a2]  # the republished step is published again
    assert seq.waiting() == 0
