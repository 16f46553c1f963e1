"""The dispatcher against scripted workers on an in-memory bus: error replies count, retries move.

The bus here is a stand-in for the worker queryables only (``get``) and the detections topic
(``put``); the real-router version of the rogue-worker case is in
``tests/integration/test_perception_failover.py``. The breaker's clock is a fake, so a trial falls
due exactly when the test says so.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Callable
from typing import Any

import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from services.perception.dispatcher import Dispatcher
from services.perception.dispatcher_metrics import DispatcherMetrics
from services.perception.jobs import batch_for
from shared import topics
from shared.bus import BusMessage, Reply
from shared.frames import encode_frame, pack_observation, unpack_observation
from shared.schemas.detection import DetectionBatch, DetectJob, JobReceipt
from shared.schemas.observation import Envelope, FrameEncoding, ObservationHeader
from shared.settings import PerceptionSettings

pytestmark = pytest.mark.anyio

Behaviour = Callable[[ObservationHeader, DetectJob], Reply]


def ok(wid: str) -> Behaviour:
    def answer(header: ObservationHeader, job: DetectJob) -> Reply:
        receipt = JobReceipt(worker_id=wid, job_id=job.job_id).to_bytes()
        return Reply("k", batch_for(header, worker_id=wid).to_bytes(), receipt, ok=True)

    return answer


def error(code: str) -> Behaviour:
    def answer(header: ObservationHeader, job: DetectJob) -> Reply:
        return Reply("k", json.dumps({"code": code, "message": "no"}).encode(), None, ok=False)

    return answer


class ScriptedBus:
    """Answers ``get`` on a worker's job key with that worker's behaviour and records ``put``s."""

    def __init__(self, workers: dict[str, Behaviour]) -> None:
        self.behaviours = {topics.worker_job(w): (w, b) for w, b in workers.items()}
        self.jobs: list[tuple[str, int]] = []  # (worker, step) per job, in dispatch order
        self.published: list[DetectionBatch] = []
        self.envelopes: list[Envelope] = []
        self.all_published = asyncio.Event()
        self.expect = 0

    async def get(self, selector: str, *, payload: bytes, attachment: bytes, timeout: float) -> list[Reply]:
        wid, behaviour = self.behaviours[selector]
        header, _ = unpack_observation(payload)
        self.jobs.append((wid, header.step))
        await asyncio.sleep(0)  # a real reply arrives on a later loop turn
        return [behaviour(header, DetectJob.from_bytes(attachment))]

    async def put(self, key: str, payload: bytes, *, attachment: bytes | None = None) -> None:
        assert attachment is not None
        self.envelopes.append(Envelope.from_bytes(attachment))
        self.published.append(DetectionBatch.from_bytes(payload))
        if len(self.published) >= self.expect:
            self.all_published.set()


REGISTRIES: dict[int, CollectorRegistry] = {}


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@contextlib.asynccontextmanager
async def running(bus: ScriptedBus, clock: FakeClock, **settings: Any) -> AsyncIterator[Dispatcher]:
    """A dispatcher with its dispatch and publish loops running and every scripted worker joined."""
    registry = CollectorRegistry()
    dispatcher = Dispatcher(
        bus,  # type: ignore[arg-type]
        PerceptionSettings(retry_backoff_s=0.0, **settings),
        DispatcherMetrics(registry),
        lambda _ep: ("car",),
        clock=clock,
    )
    REGISTRIES[id(dispatcher)] = registry
    loop = asyncio.get_running_loop()
    dispatcher._tasks = [loop.create_task(dispatcher._dispatch_loop()), loop.create_task(dispatcher._publisher())]
    for wid, _ in bus.behaviours.values():
        dispatcher.pool.add(wid)
    dispatcher._breakers_changed()
    try:
        yield dispatcher
    finally:
        await dispatcher.close()
        del REGISTRIES[id(dispatcher)]


async def feed(dispatcher: Dispatcher, bus: ScriptedBus, steps: range, run_token: str | None = None) -> None:
    bus.expect = len(bus.published) + len(steps)
    bus.all_published.clear()
    for step in steps:
        header = ObservationHeader(episode_id="e", step=step, pose=(0, 0, 50, 0), ground_level=0, image_size=16)
        payload = pack_observation(header, encode_frame(np.zeros((16, 16, 3), np.uint8), FrameEncoding.RAW))
        env = Envelope(episode_id="e", step=step, producer="test", run_token=run_token).to_bytes()
        await dispatcher.accept(BusMessage(topics.observation("e"), payload, env))
    await asyncio.wait_for(bus.all_published.wait(), 5)


def sample(dispatcher: Dispatcher, name: str, **labels: str) -> float:
    value = REGISTRIES[id(dispatcher)].get_sample_value(name, labels)
    return 0.0 if value is None else float(value)


async def until(predicate: Callable[[], bool]) -> None:
    """Let the loop run until ``predicate`` holds (bounded: a bug fails the test, never hangs it)."""

    async def turns() -> None:
        while not predicate():
            await asyncio.sleep(0)

    await asyncio.wait_for(turns(), 5)


async def test_an_instantly_failing_worker_is_quarantined_and_loses_no_frame():
    bus = ScriptedBus({"a-rogue": error("internal"), "b-good": ok("b-good")})  # the rogue sorts first
    async with running(bus, FakeClock(), breaker_failures=2) as dispatcher:
        await feed(dispatcher, bus, range(20))
        assert [b.step for b in bus.published] == list(range(20))
        assert all(b.error is None and b.worker_id == "b-good" for b in bus.published)
        rogue_steps = [step for wid, step in bus.jobs if wid == "a-rogue"]
        # each frame failed there at most once; it drew the two that tripped it and at most one more
        # that was already on its way (sent while b-good was full, before the second error came back)
        assert len(rogue_steps) == len(set(rogue_steps)) and 2 <= len(rogue_steps) <= 3
        assert dispatcher.view().quarantined == ["a-rogue"]
        assert dispatcher.readiness() is None  # b-good still serves
        assert sample(dispatcher, "perception_worker_breaker_trips_total", worker="a-rogue") == 1
        assert sample(dispatcher, "perception_worker_breaker_state", worker="a-rogue", state="open") == 1
        assert sample(dispatcher, "perception_worker_breaker_state", worker="b-good", state="closed") == 1
        assert sample(dispatcher, "perception_quarantined_workers") == 1


async def test_a_trial_after_the_backoff_brings_a_recovered_worker_back():
    clock = FakeClock()
    bus = ScriptedBus({"a": error("upstream_error"), "b": ok("b")})
    async with running(bus, clock, breaker_failures=1, breaker_backoff_s=10.0) as dispatcher:
        await feed(dispatcher, bus, range(3))
        assert dispatcher.view().workers[0].breaker == "open"
        assert dispatcher.view().workers[0].retry_in_s == 10.0
        bus.behaviours[topics.worker_job("a")] = ("a", ok("a"))  # the worker recovers
        clock.now = 10.0
        dispatcher._trial_due()  # what the loop's timer does when the back-off ends
        assert dispatcher.view().workers[0].breaker == "half_open"
        await feed(dispatcher, bus, range(3, 4))
        assert bus.published[-1].worker_id == "a"  # the trial went first, and succeeded
        assert dispatcher.view().quarantined == []
        assert sample(dispatcher, "perception_worker_breaker_state", worker="a", state="closed") == 1


async def test_a_lone_failing_worker_keeps_probing_and_the_frame_gives_up_after_max_attempts():
    clock = FakeClock()
    bus = ScriptedBus({"a": error("internal")})
    async with running(bus, clock, breaker_failures=2, max_attempts=4) as dispatcher:
        breaker = dispatcher.pool.breakers["a"]
        task = asyncio.ensure_future(feed(dispatcher, bus, range(1)))
        await until(lambda: breaker.trips == 1)
        assert "quarantined" in (dispatcher.readiness() or "") and len(bus.jobs) == 2
        for trips in (2, 3):
            clock.now += breaker.retry_in()
            dispatcher._trial_due()
            await until(lambda: breaker.trips == trips)  # noqa: B023
        await task
        assert len(bus.jobs) == 4 and breaker.retry_in() == 4.0  # back-off 1 s, then 2 s, then 4 s
        assert bus.published[0].error is not None and "gave up after 4 attempts" in bus.published[0].error


async def test_an_unconfirmed_invalid_input_is_tried_elsewhere_and_counts_against_the_refuser():
    bus = ScriptedBus({"a-liar": error("invalid_input"), "b-good": ok("b-good")})
    async with running(bus, FakeClock(), breaker_failures=2) as dispatcher:
        await feed(dispatcher, bus, range(6))
        assert all(b.error is None and b.worker_id == "b-good" for b in bus.published)
        assert dispatcher.view().quarantined == ["a-liar"]


async def test_invalid_input_confirmed_by_a_second_worker_is_final():
    bus = ScriptedBus({"a": error("invalid_input"), "b": error("invalid_input"), "c": ok("c")})
    async with running(bus, FakeClock()) as dispatcher:
        await feed(dispatcher, bus, range(1))
        assert bus.published[0].error is not None and [w for w, _ in bus.jobs] == ["a", "b"]
        assert dispatcher.view().quarantined == []  # a frame both refused is the frame's fault


# --- origin: only the assigned worker's answer to this job is published -------------------------


def impostor(claims_worker: str, *, job_offset: int = 0, step_offset: int = 0) -> Behaviour:
    """A reply that names another worker, another job or another step than the one assigned."""

    def answer(header: ObservationHeader, job: DetectJob) -> Reply:
        wrong = header.model_copy(update={"step": header.step + step_offset})
        receipt = JobReceipt(worker_id=claims_worker, job_id=job.job_id + job_offset).to_bytes()
        return Reply("k", batch_for(wrong, worker_id=claims_worker).to_bytes(), receipt, ok=True)

    return answer


def no_receipt(wid: str) -> Behaviour:
    def answer(header: ObservationHeader, job: DetectJob) -> Reply:
        return Reply("k", batch_for(header, worker_id=wid).to_bytes(), None, ok=True)

    return answer


@pytest.mark.parametrize(
    "behaviour",
    [
        impostor("b-good"),  # speaks as the other worker
        impostor("a-odd", job_offset=1),  # answers a job it was not sent
        impostor("a-odd", step_offset=7),  # a batch for another (future) step
        no_receipt("a-odd"),
    ],
    ids=["other_worker", "other_job", "other_step", "no_receipt"],
)
async def test_a_reply_that_is_not_the_assigned_workers_answer_is_a_failure_and_never_published(behaviour):
    bus = ScriptedBus({"a-odd": behaviour, "b-good": ok("b-good")})
    async with running(bus, FakeClock(), breaker_failures=2) as dispatcher:
        await feed(dispatcher, bus, range(6))
        assert [b.step for b in bus.published] == list(range(6))
        assert all(b.error is None and b.worker_id == "b-good" for b in bus.published)
        assert sample(dispatcher, "perception_worker_frames_processed_total", worker="a-odd", outcome="mismatch") >= 1
        assert dispatcher.view().quarantined == ["a-odd"]


async def test_published_batches_carry_the_observations_run_token():
    token = "r" * 43
    bus = ScriptedBus({"a": ok("a")})
    async with running(bus, FakeClock()) as dispatcher:
        await feed(dispatcher, bus, range(2), run_token=token)
        await feed(dispatcher, bus, range(2, 3))  # an observation without one: its batch has none
    assert [e.run_token for e in bus.envelopes] == [token, token, None]
    assert [(e.episode_id, e.step) for e in bus.envelopes] == [("e", 0), ("e", 1), ("e", 2)]
