"""The perception service process against in-process fake workers: API, health, error paths."""

from __future__ import annotations

import asyncio
import time

import httpx
import numpy as np
import pytest
import zenoh

from shared import topics
from shared.bus import Answer, Bus, IncomingQuery
from shared.errors import InvalidInput, UpstreamError
from shared.frames import encode_frame, pack_observation
from shared.schemas.detection import DetectionBatch, DetectJob, JobReceipt
from shared.schemas.observation import Envelope, FrameEncoding, ObservationHeader
from tests.support.procs import Proc, ServiceProcess

pytestmark = [pytest.mark.integration, pytest.mark.anyio]


def _observation(ep: str, step: int) -> tuple[bytes, bytes]:
    header = ObservationHeader(episode_id=ep, step=step, pose=(0.0, 0.0, 50.0, 0.0), ground_level=0.0, image_size=32)
    frame = np.zeros((32, 32, 3), dtype=np.uint8)
    payload = pack_observation(header, encode_frame(frame, FrameEncoding.RAW))
    return payload, Envelope(episode_id=ep, step=step, producer="test").to_bytes()


class FakeWorker:
    """A worker queryable that records its jobs and answers with ``behaviour``."""

    def __init__(self, bus: Bus, wid: str, behaviour: str = "ok") -> None:
        self.bus, self.wid, self.behaviour = bus, wid, behaviour
        self.jobs: list[DetectJob] = []

    def start(self) -> FakeWorker:
        if self.behaviour == "silent":  # answers nothing at all: a get gets zero replies
            self._q = self.bus.session.declare_queryable(
                topics.worker_job(self.wid), zenoh.handlers.Callback(lambda q: q.drop(), indirect=False)
            )
        else:
            self.bus.declare_queryable(topics.worker_job(self.wid), self._handle)
        self.bus.declare_token(topics.liveliness("perception-worker", self.wid))
        return self

    async def _handle(self, q: IncomingQuery) -> Answer:
        job = DetectJob.from_bytes(q.attachment or b"")
        self.jobs.append(job)
        if self.behaviour == "invalid":
            raise InvalidInput("this frame is unusable")
        if self.behaviour == "broken":
            raise UpstreamError("backend exploded")
        env = job.envelope
        batch = DetectionBatch(
            episode_id=env.episode_id,
            step=env.step,
            pose=(0.0, 0.0, 50.0, 0.0),
            ground_level=0.0,
            image_size=32,
            worker_id=self.wid,
        )
        receipt = JobReceipt(worker_id=self.wid, job_id=job.job_id)  # the dispatcher publishes only with it
        return Answer(batch.to_bytes(), attachment=receipt.to_bytes())


@pytest.fixture
def service(router, tmp_path):
    svc = ServiceProcess(
        "perception", router.endpoint, data_dir=tmp_path, env={"GEONAV_PERCEPTION_RETRY_BACKOFF_S": "0.01"}
    )
    Proc.start(svc)
    for _ in range(300):
        try:
            if httpx.get(f"{svc.url}/live", timeout=0.5).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        time.sleep(0.05)
    yield svc
    svc.stop()


async def _until(fn, timeout=10.0):
    for _ in range(int(timeout / 0.05)):
        value = await asyncio.to_thread(fn)
        if value:
            return value
        await asyncio.sleep(0.05)
    raise AssertionError("condition not met in time")


async def test_health_is_503_without_workers_and_200_with_one(service, bus_settings):
    r = httpx.get(f"{service.url}/health")
    assert r.status_code == 503 and any("no perception worker" in x for x in r.json()["reasons"])
    bus = await Bus.open(bus_settings, "fake")
    try:
        FakeWorker(bus, "f1").start()
        await _until(lambda: httpx.get(f"{service.url}/health").status_code == 200)
        view = httpx.get(f"{service.url}/v1/workers").json()
        assert view["workers"][0]["worker_id"] == "f1" and view["workers"][0]["usable"]
    finally:
        await bus.close()
    await _until(lambda: httpx.get(f"{service.url}/health").status_code == 503)


async def test_episode_labels_reach_the_worker_and_the_api_validates(service, bus_settings):
    base = f"{service.url}/v1/episodes"
    assert httpx.put(f"{base}/ep1", json={"labels": ["dark red car", "parking lot"]}).status_code == 200
    assert httpx.get(f"{base}/ep1").json() == {"labels": ["dark red car", "parking lot"]}
    assert httpx.put(f"{base}/ep1", json={"labels": [""]}).status_code == 422
    assert httpx.put(f"{base}/ep1", json={"labels": ["x"], "extra": 1}).status_code == 422
    assert httpx.put(f"{base}/bad%20id", json={"labels": []}).status_code == 422
    assert httpx.get(f"{base}/nope").status_code == 404
    bus = await Bus.open(bus_settings, "fake")
    try:
        fake = FakeWorker(bus, "f1").start()
        sub = bus.subscribe(topics.detections_all())
        await _until(lambda: httpx.get(f"{service.url}/health").status_code == 200)
        for ep, step in (("ep1", 0), ("ep2", 0)):
            payload, env = _observation(ep, step)
            await bus.put(topics.observation(ep), payload, attachment=env)
        it = sub.__aiter__()
        got = [DetectionBatch.from_bytes((await asyncio.wait_for(it.__anext__(), 10)).payload) for _ in range(2)]
        assert sorted(b.episode_id for b in got) == ["ep1", "ep2"]
        labels = {j.envelope.episode_id: j.labels for j in fake.jobs}
        assert labels["ep1"] == ["dark red car", "parking lot"]
        assert "car" in labels["ep2"] and "building" in labels["ep2"]  # no config: every class
    finally:
        await bus.close()
    assert httpx.delete(f"{base}/ep1").status_code == 204
    assert httpx.delete(f"{base}/ep1").status_code == 404


async def test_invalid_input_is_final_and_broken_workers_give_up_after_max_attempts(service, bus_settings):
    bus = await Bus.open(bus_settings, "fake")
    try:
        invalid = FakeWorker(bus, "inv", "invalid").start()
        sub = bus.subscribe(topics.detections_all())
        await _until(lambda: httpx.get(f"{service.url}/health").status_code == 200)
        payload, env = _observation("e", 1)
        await bus.put(topics.observation("e"), payload, attachment=env)
        it = sub.__aiter__()
        batch = DetectionBatch.from_bytes((await asyncio.wait_for(it.__anext__(), 10)).payload)
        assert batch.error and "unusable" in batch.error and len(invalid.jobs) == 1
    finally:
        await bus.close()
    await _until(lambda: httpx.get(f"{service.url}/health").status_code == 503)
    bus = await Bus.open(bus_settings, "fake2")
    try:
        broken = FakeWorker(bus, "brk", "broken").start()
        sub = bus.subscribe(topics.detections_all())
        await _until(lambda: httpx.get(f"{service.url}/health").status_code == 200)
        payload, env = _observation("e", 2)
        await bus.put(topics.observation("e"), payload, attachment=env)
        it = sub.__aiter__()
        batch = DetectionBatch.from_bytes((await asyncio.wait_for(it.__anext__(), 10)).payload)
        assert batch.error and "gave up after 5 attempts" in batch.error
        assert len(broken.jobs) == 5 and [j.attempt for j in broken.jobs] == [0, 1, 2, 3, 4]
    finally:
        await bus.close()


async def test_a_silent_worker_is_marked_unusable_and_frames_go_elsewhere(service, bus_settings):
    bus = await Bus.open(bus_settings, "fake")
    try:
        FakeWorker(bus, "a-silent", "silent").start()  # sorts first: picked first on ties
        good = FakeWorker(bus, "b-good").start()
        sub = bus.subscribe(topics.detections_all())
        await _until(lambda: len(httpx.get(f"{service.url}/v1/workers").json()["workers"]) == 2)
        for step in range(6):
            payload, env = _observation("s", step)
            await bus.put(topics.observation("s"), payload, attachment=env)
        it = sub.__aiter__()
        got = [DetectionBatch.from_bytes((await asyncio.wait_for(it.__anext__(), 10)).payload) for _ in range(6)]
        assert [b.step for b in got] == list(range(6))
        assert all(b.error is None and b.worker_id == "b-good" for b in got)
        assert len(good.jobs) == 6
        view = {w["worker_id"]: w for w in httpx.get(f"{service.url}/v1/workers").json()["workers"]}
        assert view["a-silent"]["usable"] is False and view["a-silent"]["failures"] >= 1
        metrics = httpx.get(f"{service.url}/metrics").text
        assert 'perception_redispatches_total{reason="no_reply"}' in metrics
        assert 'perception_worker_latency_seconds_count{worker="b-good"}' in metrics
    finally:
        await bus.close()
