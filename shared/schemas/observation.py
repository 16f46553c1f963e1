"""Observations: what the simulator publishes each step (pose + encoded frame).

On Zenoh the payload is ``u32 header length | ObservationHeader JSON | frame bytes`` (see
``shared.frames``) and the :class:`Envelope` rides in the attachment, so a consumer can route or drop
a stale step without decoding the image (rmw_zenoh's design).
"""

from __future__ import annotations

import time
from enum import StrEnum
from typing import Annotated

from pydantic import Field

from shared.schemas.base import EpisodeId, Finite, Message, Pose, RunToken


class FrameEncoding(StrEnum):
    RAW = "raw"  # uint8 RGB, row-major, N×N×3 — zero encode cost; the default on one host
    JPEG = "jpeg"
    PNG = "png"


class Envelope(Message):
    """Routing metadata carried in the Zenoh attachment of every bus message.

    ``run_token`` is the origin of the message: the token the orchestrator issued for this run of
    the episode. The simulator stamps it on observations, the dispatcher copies it onto the frame's
    job and detections, memory onto its acks; a receiver drops what does not carry its episode's
    token (``shared.runtoken``), so a bus login alone cannot speak for an episode.
    """

    schema_name = "envelope"

    episode_id: EpisodeId
    step: Annotated[int, Field(ge=0, le=100_000)]
    seq: Annotated[int, Field(ge=0)] = 0
    stamp_ns: Annotated[int, Field(ge=0)] = Field(default_factory=time.time_ns)
    producer: Annotated[str, Field(min_length=1, max_length=128)] = "unknown"
    schema_ref: Annotated[str, Field(max_length=128)] = ""  # "<schema_name>/v<version>" of the payload
    attempt: Annotated[int, Field(ge=0, le=1000)] = 0
    run_token: RunToken | None = Field(default=None, repr=False)


class ObservationHeader(Message):
    """Pose and frame metadata of one step's observation."""

    schema_name = "observation"

    episode_id: EpisodeId
    step: Annotated[int, Field(ge=0, le=100_000)]
    pose: Pose
    ground_level: Finite
    image_size: Annotated[int, Field(ge=16, le=4096)]
    encoding: FrameEncoding = FrameEncoding.RAW
    fenced: bool = False
    done: bool = False
    map_name: Annotated[str, Field(max_length=128)] = ""

    @property
    def altitude(self) -> float:
        return self.pose.z - self.ground_level

    @property
    def gsd_m(self) -> float:
        return 2.0 * self.altitude / self.image_size
