"""Least-loaded selection, membership, per-episode ordering."""

from __future__ import annotations

import asyncio

import pytest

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
