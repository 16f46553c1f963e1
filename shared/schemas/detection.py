"""Detections: what a perception worker produces for one frame."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field

from shared.schemas.base import EpisodeId, Finite, Message, Point, Polygon, Pose
from shared.schemas.observation import Envelope
from shared.schemas.vocab import Color, ObjectClass

Score = Annotated[float, Field(ge=0.0, le=1.0)]
PixelBox = Annotated[list[Finite], Field(min_length=4, max_length=4)]  # [x0, y0, x1, y1] image px
PixelPolygon = Annotated[list[Annotated[list[Finite], Field(min_length=2, max_length=2)]], Field(max_length=4096)]


#: Probabilities of a distribution may fall short of 1 (only the likeliest names are sent) and
#: exceed it by rounding only.
PROBABILITY_SUM_TOLERANCE = 1e-3


def _distribution(probabilities: dict[Color, float]) -> dict[Color, float]:
    if sum(probabilities.values()) > 1.0 + PROBABILITY_SUM_TOLERANCE:
        raise ValueError("colour probabilities must sum to at most 1")
    return probabilities


#: Colour name → probability, likeliest first.
ColorDistribution = Annotated[dict[Color, Score], Field(max_length=len(Color)), AfterValidator(_distribution)]


class Detection(Message):
    """One detected object, in image pixels and projected to world metres."""

    schema_name = "detection"

    label: ObjectClass
    phrase: Annotated[str, Field(max_length=200)] = ""  # the caption that produced it (open-vocabulary)
    score: Score
    box_px: PixelBox
    mask_px: PixelPolygon = Field(default_factory=list)  # outer contour [[col, row], ...]
    world_polygon: Polygon
    centroid: Point
    color: Color | None = None
    color_confidence: Score = 0.0
    #: the likeliest colour names, most likely first (``color`` is the first); empty when not estimated
    color_distribution: ColorDistribution = Field(default_factory=dict)
    embedding: Annotated[list[Finite], Field(max_length=1024)] = Field(default_factory=list)
    length_m: Annotated[float, Field(ge=0.0)] = 0.0  # long side of the min-area rectangle
    width_m: Annotated[float, Field(ge=0.0)] = 0.0
    heading_rad: Finite = 0.0  # orientation of the long side in the world frame
    area_m2: Annotated[float, Field(ge=0.0)] = 0.0


class DetectionBatch(Message):
    """All detections of one frame (episode, step); ``error`` set when the frame could not be processed."""

    schema_name = "detections"

    episode_id: EpisodeId
    step: Annotated[int, Field(ge=0, le=100_000)]
    pose: Pose
    ground_level: Finite
    image_size: Annotated[int, Field(ge=16, le=4096)]
    worker_id: Annotated[str, Field(max_length=128)] = ""
    backend: Annotated[str, Field(max_length=64)] = ""
    detections: Annotated[list[Detection], Field(max_length=2000)] = Field(default_factory=list)
    latency_ms: Annotated[float, Field(ge=0.0)] = 0.0
    error: Annotated[str, Field(max_length=2000)] | None = None


class PerceptionEpisodeConfig(Message):
    """Per-episode perception settings, set by the orchestrator before the first step."""

    schema_name = "perception_episode"

    labels: Annotated[list[Annotated[str, Field(min_length=1, max_length=100)]], Field(max_length=32)] = Field(
        default_factory=list
    )


Label = Annotated[str, Field(min_length=1, max_length=100)]


class DetectJob(Message):
    """Attachment of a perception worker job; the payload is the observation (``shared.frames`` layout).

    ``labels`` are the captions to look for (the episode's labels, or every class when the episode
    has no config); ``attempt`` counts dispatches of the same frame (failover re-dispatch);
    ``job_id`` names this dispatch, and the worker's :class:`JobReceipt` must name it back.
    """

    schema_name = "detect_job"

    envelope: Envelope
    labels: Annotated[list[Label], Field(max_length=32)] = Field(default_factory=list)
    attempt: Annotated[int, Field(ge=0, le=1000)] = 0
    job_id: Annotated[int, Field(ge=0)] = 0


class JobReceipt(Message):
    """Attachment of a worker's reply: who answered which job. The dispatcher publishes a batch
    only when the receipt names the worker it assigned the job to and the job it sent."""

    schema_name = "job_receipt"

    worker_id: Annotated[str, Field(min_length=1, max_length=128)]
    job_id: Annotated[int, Field(ge=0)]


class WorkerStatus(Message):
    """One perception worker as the dispatcher sees it."""

    schema_name = "perception_worker"

    worker_id: Annotated[str, Field(max_length=128)]
    usable: bool  # alive and not marked unusable by a failed dispatch
    inflight: Annotated[int, Field(ge=0)] = 0
    processed: Annotated[int, Field(ge=0)] = 0
    failures: Annotated[int, Field(ge=0)] = 0
    mean_latency_ms: Annotated[float, Field(ge=0.0)] = 0.0
    #: Circuit breaker: ``closed`` (in rotation), ``open`` (quarantined until ``retry_in_s``) or
    #: ``half_open`` (quarantined, one trial job admitted).
    breaker: Literal["closed", "open", "half_open"] = "closed"
    consecutive_failures: Annotated[int, Field(ge=0)] = 0
    trips: Annotated[int, Field(ge=0)] = 0  # times the breaker opened
    retry_in_s: Annotated[float, Field(ge=0.0)] = 0.0


class WorkersView(Message):
    """``GET /v1/workers`` of the perception service."""

    schema_name = "perception_workers"

    workers: list[WorkerStatus] = Field(default_factory=list)
    queued: Annotated[int, Field(ge=0)] = 0  # frames waiting for a worker
    inflight: Annotated[int, Field(ge=0)] = 0
    quarantined: list[str] = Field(default_factory=list)  # live workers whose breaker is not closed
