"""Job parsing (bad frames become error batches) and the micro-batcher."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from services.perception.batcher import Batcher
from services.perception.detector import Detector
from services.perception.jobs import parse_job
from shared.errors import InvalidInput
from shared.frames import encode_frame, pack_observation
from shared.schemas.detection import DetectJob
from shared.schemas.observation import Envelope, FrameEncoding, ObservationHeader
from shared.settings import PerceptionWorkerSettings

pytestmark = pytest.mark.anyio


def _header(step=0, size=32, z=50.0):
    return ObservationHeader(episode_id="e", step=step, pose=(0.0, 0.0, z, 0.0), ground_level=0.0, image_size=size)


def _job(step=0, labels=("car",)):
    return DetectJob(envelope=Envelope(episode_id="e", step=step), labels=list(labels)).to_bytes()


def _textured(n):
    return (np.arange(n * n * 3, dtype=np.uint32).reshape(n, n, 3) % 251).astype(np.uint8)


def _payload(header, frame=None, encoding=FrameEncoding.RAW):
    frame = _textured(header.image_size) if frame is None else frame
    return pack_observation(header.model_copy(update={"encoding": encoding}), encode_frame(frame, encoding))


def test_a_good_job_parses():
    job = parse_job(_payload(_header()), _job())
    assert job.error is None and job.frame is not None and job.frame.shape == (32, 32, 3) and job.labels == ("car",)


@pytest.mark.parametrize(
    ("payload", "attachment", "need_labels", "words"),
    [
        (_payload(_header(), np.zeros((16, 16, 3), np.uint8)), _job(), False, "bytes"),
        (pack_observation(_header().model_copy(update={"encoding": FrameEncoding.JPEG}), b"xx"), _job(), False, "jpeg"),
        (_payload(_header(), np.zeros((16, 16, 3), np.uint8), FrameEncoding.PNG), _job(), False, "16×16"),
        (_payload(_header(z=-1.0)), _job(), False, "altitude"),
        (_payload(_header()), _job(step=3), False, "envelope"),
        (_payload(_header()), _job(labels=()), True, "empty label list"),
    ],
)
def test_bad_frames_become_errors(payload, attachment, need_labels, words):
    job = parse_job(payload, attachment, need_labels=need_labels)
    assert job.frame is None and job.error is not None and words in job.error


@pytest.mark.parametrize(
    ("level", "words"), [(0, "black"), (255, "saturated"), (128, "flat level (128)"), (1, "black")]
)
def test_a_blank_frame_is_an_error_batch_with_the_reason(level, words):
    frame = np.full((32, 32, 3), level, np.uint8)
    frame[5, 7] = min(level + 2, 255)  # sensor noise within the blank range
    job = parse_job(_payload(_header(), frame), _job())
    assert job.frame is None and job.error is not None and "blank frame" in job.error and words in job.error


def test_a_frame_with_anything_in_it_is_not_blank():
    frame = np.zeros((32, 32, 3), np.uint8)
    frame[31, 31] = 40  # one lit pixel that the strided sample misses
    assert parse_job(_payload(_header(), frame), _job()).error is None


@pytest.mark.parametrize("attachment", [None, b"", b"{}", b"nonsense"])
def test_unreadable_attachments_are_invalid_input(attachment):
    with pytest.raises(InvalidInput):
        parse_job(_payload(_header()), attachment)


def test_unreadable_header_is_invalid_input():
    with pytest.raises(InvalidInput):
        parse_job(b"\x00\x00\x00\x05{bad}", _job())


class Recorder(Detector):
    def __init__(self, fail: bool = False) -> None:
        super().__init__(PerceptionWorkerSettings())
        self.calls: list[int] = []
        self.fail = fail

    def detect(self, frames, headers, labels):
        self.calls.append(len(frames))
        if self.fail:
            raise RuntimeError("boom")
        return [[] for _ in frames]


async def test_batcher_groups_waiting_jobs_and_survives_a_failing_detector():
    det = Recorder()
    batcher = Batcher(det, worker_id="w", backend="rec", batch_size=4, batch_wait_ms=50)
    batcher.start()
    try:
        jobs = [parse_job(_payload(_header(step=i)), _job(step=i)) for i in range(6)]
        results = await asyncio.gather(*(batcher.submit(j) for j in jobs))
        assert [b.step for b in results] == list(range(6))
        assert sum(det.calls) == 6 and max(det.calls) <= 4 and len(det.calls) < 6
        assert all(b.worker_id == "w" and b.error is None for b in results)
        bad = parse_job(_payload(_header(), np.zeros((8, 8, 3), np.uint8)), _job())
        assert (await batcher.submit(bad)).error is not None  # answered without inference
    finally:
        await batcher.close()
    failing = Batcher(Recorder(fail=True), worker_id="w", backend="rec")
    failing.start()
    try:
        batch = await failing.submit(parse_job(_payload(_header()), _job()))
        assert batch.error is not None and "RuntimeError: boom" in batch.error
    finally:
        await failing.close()


async def test_batches_only_group_equal_labels():
    det = Recorder()
    batcher = Batcher(det, worker_id="w", backend="rec", batch_size=8, batch_wait_ms=30)
    batcher.start()
    try:
        jobs = [
            parse_job(_payload(_header(step=i)), _job(step=i, labels=("car",) if i % 2 else ("road",)))
            for i in range(6)
        ]
        await asyncio.gather(*(batcher.submit(j) for j in jobs))
        assert sorted(det.calls) == [3, 3]
    finally:
        await batcher.close()
