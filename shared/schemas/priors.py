"""Geographic priors: the named landmarks with contours the UAV gets at t = 0."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator

from shared.geometry import Bounds, polygon_centroid
from shared.schemas.base import Finite, Message, Name, Point, Polygon
from shared.schemas.vocab import LandmarkCategory


class BoundsModel(Message):
    schema_name = "bounds"

    x_min: Finite
    y_min: Finite
    x_max: Finite
    y_max: Finite

    @model_validator(mode="after")
    def _ordered(self) -> BoundsModel:
        if not (self.x_max > self.x_min and self.y_max > self.y_min):
            raise ValueError("bounds need x_max > x_min and y_max > y_min")
        return self

    def to_bounds(self) -> Bounds:
        return Bounds(self.x_min, self.y_min, self.x_max, self.y_max)

    @classmethod
    def of(cls, b: Bounds) -> BoundsModel:
        return cls(x_min=b.x_min, y_min=b.y_min, x_max=b.x_max, y_max=b.y_max)


class Landmark(Message):
    """A named place (OSM-like): road, building, POI, parking lot, green space."""

    schema_name = "landmark"

    name: Name
    category: LandmarkCategory = LandmarkCategory.OTHER
    object_type: Annotated[str, Field(max_length=100)] = ""  # the raw dataset type, e.g. "TrafficRoad"
    polygon: Polygon
    centroid: Point | None = None

    @model_validator(mode="after")
    def _fill_centroid(self) -> Landmark:
        if self.centroid is None:
            c = polygon_centroid(self.polygon)
            # finite corners can still overflow the area sums: a non-finite centroid would be
            # serialised as null and never validate again (a stored request that cannot be read back)
            if not (math.isfinite(c.x) and math.isfinite(c.y)):
                raise ValueError("the polygon's centroid is not finite (coordinates too large)")
            object.__setattr__(self, "centroid", c)
        return self

    @property
    def center(self) -> Point:
        assert self.centroid is not None
        return self.centroid


class GeoPriors(Message):
    """All landmarks of a map plus the map's frame (bounds, ground level)."""

    schema_name = "priors"

    map_name: Annotated[str, Field(min_length=1, max_length=128)]
    bounds: BoundsModel
    ground_level: Finite
    landmarks: Annotated[list[Landmark], Field(max_length=5000)] = Field(default_factory=list)

    def by_name(self, name: str) -> Landmark | None:
        for lm in self.landmarks:
            if lm.name == name:
                return lm
        return None
