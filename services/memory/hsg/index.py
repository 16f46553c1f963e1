"""An incremental uniform-grid index over object centroids.

Objects are inserted, moved and queried every step, so a tree rebuilt on change (STRtree) would be
rebuilt constantly; a hash grid makes each of those O(1) plus the objects in the touched cells.
Landmarks are static and use a shapely STRtree instead (see :mod:`services.memory.hsg.graph`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator


class GridIndex:
    """Points (with a radius each) bucketed in square cells of ``cell_m`` metres."""

    def __init__(self, cell_m: float = 8.0) -> None:
        self.cell_m = cell_m
        self._cells: dict[tuple[int, int], dict[str, tuple[float, float, float]]] = {}
        self._where: dict[str, tuple[int, int]] = {}

    def __len__(self) -> int:
        return len(self._where)

    def __contains__(self, key: object) -> bool:
        return key in self._where

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return math.floor(x / self.cell_m), math.floor(y / self.cell_m)

    def put(self, key: str, x: float, y: float, radius: float = 0.0) -> None:
        """Insert or move ``key``."""
        cell = self._cell(x, y)
        old = self._where.get(key)
        if old is not None and old != cell:
            bucket = self._cells[old]
            del bucket[key]
            if not bucket:
                del self._cells[old]
        self._cells.setdefault(cell, {})[key] = (x, y, radius)
        self._where[key] = cell

    def remove(self, key: str) -> None:
        cell = self._where.pop(key, None)
        if cell is None:
            return
        bucket = self._cells[cell]
        del bucket[key]
        if not bucket:
            del self._cells[cell]

    def within(self, x: float, y: float, r: float) -> Iterator[tuple[str, float, float, float, float]]:
        """(key, x, y, radius, distance) of every point whose centre is within ``r`` of (x, y)."""
        c = self.cell_m
        i0, i1 = math.floor((x - r) / c), math.floor((x + r) / c)
        j0, j1 = math.floor((y - r) / c), math.floor((y + r) / c)
        r2 = r * r
        cells = self._cells
        if (i1 - i0 + 1) * (j1 - j0 + 1) > len(cells):
            # A window wider than the occupied cells (a road's reach spans hundreds of metres): walk
            # the occupied cells instead of probing thousands of empty ones, in the same cell order
            # as the probe below, so every caller sees the same points in the same order.
            inside = sorted(ij for ij in cells if i0 <= ij[0] <= i1 and j0 <= ij[1] <= j1)
            buckets = [cells[ij] for ij in inside]
        else:
            buckets = [b for i in range(i0, i1 + 1) for j in range(j0, j1 + 1) if (b := cells.get((i, j)))]
        for bucket in buckets:
            for key, (px, py, pr) in bucket.items():
                dx, dy = px - x, py - y
                d2 = dx * dx + dy * dy
                if d2 <= r2:
                    yield key, px, py, pr, math.sqrt(d2)
