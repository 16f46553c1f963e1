"""Detections: what a perception worker produces for one frame."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from shared.schemas.base import EpisodeId, Finite, Message, Point, Polygon, Pose
from shared.schemas.vocab import Color, ObjectClass

Score = Annotated[float, Field(ge=0.0, le=1.0)]
PixelBox = Annotated[list[Finite], Field(min_length=4, max_length=4)]  # [x0, y0, x1, y1] image px
PixelPolygon = Annotated[list[Annotated[list[Finite], Field(min_length=2, max_length=2)]], Field(max_length=4096)]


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
