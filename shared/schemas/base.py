"""Base classes and field types for every message the stack exchanges.

Inputs forbid unknown fields (a typo in a REST body or a Zenoh payload is an error, not silently
ignored). Every message family carries a schema name and version as class variables; the version
also ends each Zenoh key (``shared.topics``) so that a v2 publisher never feeds a v1 subscriber.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Self

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from shared.geometry import Point2D, Pose4D


def _finite_pose(p: Pose4D) -> Pose4D:
    for name, v in zip(p._fields, p, strict=True):
        if not math.isfinite(v):
            raise ValueError(f"pose.{name} must be a finite number")
    return p


def _finite_point(p: Point2D) -> Point2D:
    if not (math.isfinite(p.x) and math.isfinite(p.y)):
        raise ValueError("point coordinates must be finite numbers")
    return p


def _polygon(points: list[Point2D]) -> list[Point2D]:
    if len(points) < 3:
        raise ValueError("a polygon needs at least 3 points")
    for p in points:
        _finite_point(p)
    return points


#: A float that is neither NaN nor infinite; checked inside pydantic-core (no Python call per value, which
#: matters for detection batches of thousands of floats).
Finite = Annotated[float, Field(allow_inf_nan=False)]
#: A pose as ``[x, y, z, yaw]`` (world metres, z absolute, yaw radians, 0 = east, CCW).
Pose = Annotated[Pose4D, AfterValidator(_finite_pose)]
#: A ground point as ``[x, y]`` in world metres.
Point = Annotated[Point2D, AfterValidator(_finite_point)]
#: An implicitly closed polygon ``[[x, y], ...]`` in world metres (at least 3 points).
Polygon = Annotated[list[Point], AfterValidator(_polygon), Field(max_length=10_000)]
EpisodeId = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:\-]+$")]
#: An episode run's token (``shared.runtoken``): URL-safe base64, long enough not to be guessed,
#: short enough that a forged envelope cannot carry a payload in it.
RunToken = Annotated[str, Field(min_length=16, max_length=128, pattern=r"^[A-Za-z0-9_\-]+$")]
Name = Annotated[str, Field(min_length=1, max_length=200)]


class Message(BaseModel):
    """Base of every schema: unknown fields are rejected; values validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, populate_by_name=True)

    schema_name: ClassVar[str] = "message"
    schema_version: ClassVar[int] = 1

    @classmethod
    def schema_id(cls) -> str:
        return f"{cls.schema_name}/v{cls.schema_version}"

    def to_bytes(self) -> bytes:
        return self.model_dump_json(by_alias=True).encode()

    @classmethod
    def from_bytes(cls, data: bytes | bytearray | memoryview) -> Self:
        return cls.model_validate_json(bytes(data))

    def json_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json", by_alias=True)
