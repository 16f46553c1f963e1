"""The schematic cognitive map's state: M_t = M_{t−1} ∪ Δ(I_t) (paper §4.2).

Priors (landmark contours and names) are fixed at init; each applied batch adds a pose to the
trajectory and the camera footprint (``shared.geometry.footprint``) to the explored area, a raster
over the block at ``explored_cell_m`` (row 0 = north edge, column 0 = west edge). The observed
objects are the HSG's object nodes (the merged view, with their ids), passed in when rendering.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from shared.errors import InvalidInput
from shared.geometry import Bounds, Point2D, Pose4D, footprint
from shared.schemas.priors import GeoPriors

SUBPIXEL_BITS = 4
#: The largest explored raster the priors' bounds may ask for (an 8 km square at 1 m cells, 64 MB).
MAX_GRID_CELLS = 64_000_000


@dataclass(frozen=True, slots=True)
class PoseRecord:
    step: int
    pose: Pose4D
    ground_level: float
    image_size: int

    @property
    def footprint(self) -> list[Point2D]:
        return footprint(self.pose, self.ground_level)


def grid_shape(bounds: Bounds, cell_m: float) -> tuple[int, int]:
    """(height, width) of a grid of ``cell_m`` cells covering the bounds."""
    return max(1, math.ceil(bounds.height / cell_m - 1e-9)), max(1, math.ceil(bounds.width / cell_m - 1e-9))


def fill_footprint(grid: NDArray[np.uint8], corners: list[Point2D], bounds: Bounds, cell_m: float) -> None:
    """Mark the cells whose centre lies in the footprint (cv2 fills by pixel centre)."""
    pts = np.array([[(p.x - bounds.x_min) / cell_m - 0.5, (bounds.y_max - p.y) / cell_m - 0.5] for p in corners])
    scaled = np.round(pts * (1 << SUBPIXEL_BITS)).astype(np.int32)
    cv2.fillPoly(grid, [scaled], 1, lineType=cv2.LINE_8, shift=SUBPIXEL_BITS)


class CognitiveMap:
    def __init__(self, priors: GeoPriors, explored_cell_m: float = 1.0) -> None:
        self.priors = priors
        self.bounds = priors.bounds.to_bounds()
        self.cell_m = explored_cell_m
        h, w = grid_shape(self.bounds, explored_cell_m)
        if h * w > MAX_GRID_CELLS:  # the bounds come from the request: never allocate what they ask for
            raise InvalidInput(
                f"priors.bounds of {self.bounds.width:.3g} x {self.bounds.height:.3g} m need {w} x {h} cells "
                f"of {explored_cell_m:g} m (at most {MAX_GRID_CELLS})"
            )
        self.explored = np.zeros((h, w), dtype=np.uint8)
        self.poses: list[PoseRecord] = []
        self.version = 0

    def add_observation(self, step: int, pose: Pose4D, ground_level: float, image_size: int) -> None:
        rec = PoseRecord(step, Pose4D(*pose), float(ground_level), int(image_size))
        self.poses.append(rec)
        fill_footprint(self.explored, rec.footprint, self.bounds, self.cell_m)
        self.version += 1

    @property
    def current(self) -> PoseRecord | None:
        return self.poses[-1] if self.poses else None

    def view_field(self) -> list[Point2D]:
        """The current camera footprint (empty before the first pose)."""
        return self.current.footprint if self.current else []

    def explored_m2(self) -> float:
        return float(self.explored.sum()) * self.cell_m * self.cell_m

    def explored_grid(self, cell_m: float) -> NDArray[np.bool_]:
        """The explored area at another cell size, rasterised from the footprints themselves."""
        if math.isclose(cell_m, self.cell_m):
            return self.explored.astype(bool)
        grid = np.zeros(grid_shape(self.bounds, cell_m), dtype=np.uint8)
        for rec in self.poses:
            fill_footprint(grid, rec.footprint, self.bounds, cell_m)
        return grid.astype(bool)

    def dump_state(self) -> list[list[float]]:
        return [[r.step, *r.pose, r.ground_level, r.image_size] for r in self.poses]

    @classmethod
    def from_state(cls, priors: GeoPriors, state: list[list[float]], explored_cell_m: float = 1.0) -> CognitiveMap:
        m = cls(priors, explored_cell_m)
        for step, x, y, z, yaw, gl, size in state:
            m.add_observation(int(step), Pose4D(x, y, z, yaw), gl, int(size))
        return m
