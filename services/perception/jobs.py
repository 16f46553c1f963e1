"""A worker job on the wire: parse and validate it, and wrap detections (or the error) in a batch.

A job is the observation payload (``shared.frames`` layout) plus a :class:`DetectJob` attachment.
An attachment or header that cannot be read is an :class:`InvalidInput` (the worker answers with an
error reply: without a valid header there is no pose to put in a batch); everything wrong with a
readable frame — size, dtype, encoding, altitude, labels — becomes a :class:`DetectionBatch` with
``error`` set, so one bad frame never costs a worker.

A job whose observation has an empty frame section was sent by reference: the worker fetches the
frame from the simulator itself (:mod:`services.perception.frame_fetch`) between
:func:`read_job` and :func:`check_job`; :func:`parse_job` is both for a frame that came inline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import ValidationError

from services.perception.detector import RGBImage
from shared.errors import InvalidInput
from shared.frames import decode_frame, unpack_observation
from shared.schemas.detection import DetectionBatch, DetectJob
from shared.schemas.observation import ObservationHeader


@dataclass(frozen=True, slots=True)
class ParsedJob:
    """A job whose header is valid; ``frame`` is None when ``error`` says why it cannot be used."""

    job: DetectJob
    header: ObservationHeader
    frame: RGBImage | None
    error: str | None = None

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(self.job.labels)


def parse_job(payload: bytes, attachment: bytes | None, *, need_labels: bool = False) -> ParsedJob:
    """Validate a job whose frame came inline; raises InvalidInput only when no batch can be formed."""
    job, header, data = read_job(payload, attachment)
    return check_job(job, header, data, need_labels=need_labels)


def read_job(payload: bytes, attachment: bytes | None) -> tuple[DetectJob, ObservationHeader, memoryview]:
    """The job, its header and its frame bytes, not yet checked; empty bytes: sent by reference
    (:func:`by_reference`). InvalidInput when there is no readable job or header."""
    if not attachment:
        raise InvalidInput("job has no DetectJob attachment")
    try:
        job = DetectJob.from_bytes(attachment)
    except ValidationError as exc:
        raise InvalidInput(f"bad DetectJob attachment: {exc.errors()[0]['msg']}") from None
    header, data = unpack_observation(payload)
    return job, header, data


def by_reference(data: bytes | memoryview) -> bool:
    """A job whose observation has no frame bytes: the frame waits at ``topics.frame(episode, seq)``."""
    return len(data) == 0


def job_problem(job: DetectJob, header: ObservationHeader, *, need_labels: bool = False) -> str | None:
    """Why the job cannot be run whatever its frame holds (checked before a frame is fetched)."""
    error = _header_problem(job, header)
    if error is None and need_labels and not job.labels:
        error = "empty label list: this backend needs at least one label to look for"
    return error


def check_job(
    job: DetectJob, header: ObservationHeader, data: bytes | memoryview, *, need_labels: bool = False
) -> ParsedJob:
    """Check a read job with its frame bytes (inline or fetched) and decode the frame."""
    error = job_problem(job, header, need_labels=need_labels)
    if error is not None:
        return ParsedJob(job, header, None, error)
    try:
        frame = decode_frame(data, header.encoding, header.image_size)
    except InvalidInput as exc:
        return ParsedJob(job, header, None, exc.message)
    if frame.dtype != np.uint8 or frame.shape != (header.image_size, header.image_size, 3):
        return ParsedJob(job, header, None, f"frame must be {header.image_size}²×3 uint8, got {frame.shape}")
    blank = blank_frame(frame)
    if blank is not None:
        return ParsedJob(job, header, None, blank)
    return ParsedJob(job, header, frame)


#: A frame whose every pixel lies within this many levels of one value shows nothing to detect.
BLANK_RANGE = 2


def blank_frame(frame: np.ndarray) -> str | None:
    """Why a frame shows nothing (all black, saturated, one flat colour), or None. A strided sample
    is read first, so an ordinary frame costs a few microseconds."""
    sample = frame[::16, ::16]
    if int(sample.max()) - int(sample.min()) > BLANK_RANGE:
        return None
    lo, hi = int(frame.min()), int(frame.max())
    if hi - lo > BLANK_RANGE:
        return None
    what = "black" if hi <= 10 else "saturated" if lo >= 245 else f"one flat level ({lo})"
    return f"blank frame: every pixel is {what} (camera off, covered or overexposed); nothing to detect"


def _header_problem(job: DetectJob, header: ObservationHeader) -> str | None:
    env = job.envelope
    if (env.episode_id, env.step) != (header.episode_id, header.step):
        return (
            f"envelope is {env.episode_id}/{env.step} but the observation header is {header.episode_id}/{header.step}"
        )
    if header.altitude <= 0.0:
        return f"camera altitude {header.altitude:.2f} m is not above the ground"
    return None


def batch_for(header: ObservationHeader, *, worker_id: str = "", backend: str = "") -> DetectionBatch:
    """An empty batch for the frame of ``header``."""
    return DetectionBatch(
        episode_id=header.episode_id,
        step=header.step,
        pose=header.pose,
        ground_level=header.ground_level,
        image_size=header.image_size,
        worker_id=worker_id,
        backend=backend,
    )


def error_batch(header: ObservationHeader, error: str, *, worker_id: str = "", backend: str = "") -> DetectionBatch:
    batch = batch_for(header, worker_id=worker_id, backend=backend)
    batch.error = error[:2000]
    return batch
