"""What is already built on a block: a spatial hash of footprints, and how deep a plot may reach.

Plots are not skipped where they would touch something: a plot laid along a street is cut back
to the depth at which it first meets a street, another plot or the block edge
(:meth:`Occupancy.clear_depth`), so back gardens meet back gardens and corners are filled.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import shapely
from shapely import box
from shapely.geometry.base import BaseGeometry

from services.simulator.synth.streets import OrientedFrame
from shared.geometry import Bounds

CELL_M = 25.0


class Occupancy:
    """Footprints in a grid of ``CELL_M`` cells; queries touch only the cells a shape covers."""

    def __init__(self, bounds: Bounds, margin: float = 1.0, edges: bool = True) -> None:
        self._shapes: list[BaseGeometry] = []
        self._cells: defaultdict[tuple[int, int], list[int]] = defaultdict(list)
        self._edges: list[int] = []
        if edges:
            self._add_edges(bounds, margin)

    def _add_edges(self, b: Bounds, margin: float) -> None:
        big = 1000.0
        x0, y0, x1, y1 = b.x_min + margin, b.y_min + margin, b.x_max - margin, b.y_max - margin
        for edge in (
            box(x0 - big, y0 - big, x0, y1 + big),
            box(x1, y0 - big, x1 + big, y1 + big),
            box(x0, y0 - big, x1, y0),
            box(x0, y1, x1, y1 + big),
        ):
            self._edges.append(len(self._shapes))  # the block edge: every query sees it
            self._shapes.append(edge)

    def _keys(self, geom: BaseGeometry) -> list[tuple[int, int]]:
        x0, y0, x1, y1 = geom.bounds
        i0, i1 = math.floor(x0 / CELL_M), math.floor(x1 / CELL_M)
        j0, j1 = math.floor(y0 / CELL_M), math.floor(y1 / CELL_M)
        return [(i, j) for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)]

    def add(self, geom: BaseGeometry) -> None:
        keys = self._keys(geom)
        if len(keys) <= 4:
            idx = len(self._shapes)
            self._shapes.append(geom)
            for k in keys:
                self._cells[k].append(idx)
            return
        # A long shape (a street) is kept cut into its cells: each query then clips small pieces.
        cells = np.array([box(i * CELL_M, j * CELL_M, (i + 1) * CELL_M, (j + 1) * CELL_M) for i, j in keys])
        for k, piece in zip(keys, shapely.intersection(cells, geom), strict=True):
            if not piece.is_empty:
                self._cells[k].append(len(self._shapes))
                self._shapes.append(piece)

    def near(self, geom: BaseGeometry) -> list[BaseGeometry]:
        """Shapes whose cells ``geom`` touches (and the block edge), in the order they were added."""
        found = set(self._edges)
        for k in self._keys(geom):
            found.update(self._cells.get(k, ()))
        return [self._shapes[i] for i in sorted(found)]

    def hits(self, geom: BaseGeometry) -> list[BaseGeometry]:
        cands = self.near(geom)
        if not cands:
            return []
        mask = shapely.intersects(np.array(cands, dtype=object), geom)
        return [c for c, m in zip(cands, mask, strict=True) if m]

    def free(self, geom: BaseGeometry) -> bool:
        return not self.hits(geom)

    def clear_depth(self, f: OrientedFrame, u0: float, u1: float, v0: float, v_max: float) -> float:
        """How far (in v, from the frame's front) the strip ``u0..u1`` reaches before it meets anything."""
        strip = f.polygon(u0, u1, v0, v_max)
        nx, ny = f.normal
        hits = self.hits(strip)
        if not hits:
            return v_max
        xy = shapely.get_coordinates(shapely.intersection(np.array(hits, dtype=object), strip))
        if len(xy) == 0:
            return v_max
        v = (xy[:, 0] - f.ox) * nx + (xy[:, 1] - f.oy) * ny
        return max(min(v_max, float(v.min())), v0)
