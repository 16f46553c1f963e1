"""Record models of the CityNav / CityRefer files, shared by the loader (validation) and the writer.

Known fields are validated; unknown ones are ignored (real releases carry extra keys). The
synthetic generator adds optional fields the reference code does not read: ``category``,
``attributes`` and ``yaw`` on objects, ``constraints`` on processed descriptions and
``reference_length_m`` on trajectories.

The georeference file ``rgbd/<map>.json`` is this project's own small format: map bounds, raster
scale, ground level and an optional height raster. A release as shipped has none; its GeoTIFF tags
are read by :mod:`services.simulator.datasets.geotiff`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator

from shared.schemas.vocab import LandmarkCategory


def _finite_list(v: list[float]) -> list[float]:
    if not all(math.isfinite(x) for x in v):
        raise ValueError("must contain finite numbers")
    return v


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3), AfterValidator(_finite_list)]
Vec2 = Annotated[list[float], Field(min_length=2, max_length=2), AfterValidator(_finite_list)]
AttrValue = str | int | float | bool


class _Record(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True)


class ObjectRecord(_Record):
    """One entry of ``cityrefer/objects.json`` (``{map: {id: record}}``)."""

    map_name: str
    id: int
    name: str = ""
    object_type: str
    position: Vec3
    dimension: Vec3
    descriptions: list[str] = Field(default_factory=list)
    contour: list[Vec2] | None = None
    category: LandmarkCategory | None = None
    attributes: dict[str, AttrValue] = Field(default_factory=dict)
    yaw: float = 0.0

    @field_validator("name", mode="before")
    @classmethod
    def _none_name(cls, v: Any) -> Any:
        return "" if v is None else v


class ProcessedDescriptionRecord(_Record):
    """One entry of ``cityrefer/processed_descriptions.json`` (``{map: {id: [record, ...]}}``)."""

    target: str = ""
    landmarks: list[str] = Field(default_factory=list)
    surroundings: list[str] = Field(default_factory=list)
    constraints: list[dict[str, Any]] = Field(default_factory=list)


class TrajectoryRecord(_Record):
    """One MTurk trajectory of ``citynav/citynav_<split>[_<difficulty>].json``."""

    area: str
    block: str
    object_ids: Annotated[list[int], Field(min_length=1)]
    ann_ids: Annotated[list[int], Field(min_length=1)]
    descriptions: Annotated[list[str], Field(min_length=1)]
    trajectory: Annotated[list[list[float]], Field(min_length=1)]
    marker_positions: list[list[float]] = Field(default_factory=list)
    target_positions: list[list[float]] = Field(default_factory=list)
    total_score: float | None = None
    dist_marker_to_target: float | None = None
    split: str | None = None
    dist_start_to_target: float | None = None
    reference_length_m: float | None = None

    @field_validator("block", mode="before")
    @classmethod
    def _block_str(cls, v: Any) -> Any:
        return str(v) if isinstance(v, int) else v

    @field_validator("trajectory")
    @classmethod
    def _poses(cls, v: list[list[float]]) -> list[list[float]]:
        for i, p in enumerate(v):
            if len(p) not in (5, 6):
                raise ValueError(f"pose {i} has {len(p)} values, expected 5 (x,y,z,yaw,pitch) or 6 (x,y,z,dx,dy,dz)")
            if not all(math.isfinite(x) for x in p):
                raise ValueError(f"pose {i} has a non-finite value")
        return v

    @property
    def map_name(self) -> str:
        return f"{self.area}_block_{self.block}"

    def start_xy_yaw(self) -> tuple[float, float, float]:
        p = self.trajectory[0]
        yaw = p[3] if len(p) == 5 else math.atan2(p[4], p[3])
        return p[0], p[1], yaw


class BoundsRecord(_Record):
    x_min: float
    y_min: float
    x_max: float
    y_max: float


class HeightRecord(_Record):
    file: str
    ppm: Annotated[float, Field(gt=0.0)]
    scale_m: Annotated[float, Field(gt=0.0)] = 0.01  # metres per stored unit (uint16 PNG)


class GeoreferenceRecord(_Record):
    """``rgbd/<map>.json``: where the orthophoto ``rgbd/<map>.png`` sits in the world."""

    map_name: str
    bounds: BoundsRecord
    ppm: Annotated[float, Field(gt=0.0, le=100.0)]  # raster pixels per metre
    ground_level: float
    image: str
    height: HeightRecord | None = None
