"""Greedy label placement: each label takes the first candidate spot around its anchor that overlaps
no label placed before it (labels are placed in priority order) and covers (almost) no drawn object;
when no spot is free, the one with the least overlap is used, so overlaps happen only where
unavoidable.

Placed labels are recorded in a coarse occupancy grid (4 px cells) and drawn objects are counted
with a summed-area table of the "ink" mask, so testing a spot costs O(1) whatever the scene holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

Box = tuple[float, float, float, float]  # x0, y0, x1, y1 (canvas pixels)
CELL_PX = 4
LABEL_WEIGHT = 1000.0  # a pixel of another label costs as much as this many pixels of ink


def overlap_area(a: Box, b: Box) -> float:
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return w * h if w > 0 and h > 0 else 0.0


def ink_table(mask: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Summed-area table of a mask, counting non-zero pixels (shape (h+1, w+1))."""
    return np.asarray(cv2.integral((mask > 0).astype(np.uint8), sdepth=cv2.CV_64F), dtype=np.float64)


@dataclass
class LabelPlacer:
    width: int
    height: int
    ink: NDArray[np.float64] | None = None
    placed: list[Box] = field(default_factory=list)
    _occ: NDArray[np.uint8] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._occ = np.zeros((math.ceil(self.height / CELL_PX), math.ceil(self.width / CELL_PX)), dtype=np.uint8)

    def _cells(self, b: Box, outward: bool) -> tuple[int, int, int, int]:
        if outward:  # a placed box marks every cell it touches
            return int(b[0] // CELL_PX), int(b[1] // CELL_PX), math.ceil(b[2] / CELL_PX), math.ceil(b[3] / CELL_PX)
        # a tested box counts the cells it covers (touching a neighbour's edge is not an overlap)
        return math.ceil(b[0] / CELL_PX), math.ceil(b[1] / CELL_PX), int(b[2] // CELL_PX), int(b[3] // CELL_PX)

    def block(self, boxes: list[Box]) -> None:
        """Reserve areas (legend, scale bar) no label may cover."""
        for b in boxes:
            self._add(b)

    def _add(self, b: Box) -> None:
        self.placed.append(b)
        c0, r0, c1, r1 = self._cells(b, True)
        self._occ[max(r0, 0) : r1, max(c0, 0) : c1] = 1

    def label_overlap(self, b: Box) -> float:
        """Area (px², to the cell) of ``b`` already taken by placed labels."""
        c0, r0, c1, r1 = self._cells(b, False)
        if c1 <= c0 or r1 <= r0:
            return 0.0
        return float(self._occ[max(r0, 0) : r1, max(c0, 0) : c1].sum()) * CELL_PX * CELL_PX

    def ink_pixels(self, b: Box) -> float:
        if self.ink is None:
            return 0.0
        x0, y0 = max(int(b[0]), 0), max(int(b[1]), 0)
        x1, y1 = min(int(b[2]), self.width), min(int(b[3]), self.height)
        if x1 <= x0 or y1 <= y0:
            return 0.0
        t = self.ink
        return float(t[y1, x1] - t[y0, x1] - t[y1, x0] + t[y0, x0])

    def place(
        self,
        anchors: list[tuple[float, float]],
        w: float,
        h: float,
        *,
        required: bool = True,
        use_ink: bool = True,
        tries: int = 9,
        max_ink: float = 1.0,
        accept_ink: float = 0.0,
    ) -> Box | None:
        """A w×h box centred near one of ``anchors`` (tried in order).

        A spot is taken at once when it overlaps no label and at most ``accept_ink`` of its area is
        ink. When nothing is free: a required label takes the least-overlapping spot; an optional one
        is dropped unless that spot overlaps no label and covers at most ``max_ink`` of it in ink.
        """
        gap = 3.0
        offsets = [
            (0.0, 0.0),
            (0.0, -h - gap),
            (0.0, h + gap),
            (w + gap, 0.0),
            (-w - gap, 0.0),
            (w + gap, -h - gap),
            (-w - gap, -h - gap),
            (w + gap, h + gap),
            (-w - gap, h + gap),
        ]
        best: tuple[float, Box] | None = None
        free_ink = accept_ink * w * h
        for ax, ay in anchors:
            for dx, dy in offsets[:tries]:
                x0 = min(max(ax + dx - w / 2, 0.0), self.width - w)
                y0 = min(max(ay + dy - h / 2, 0.0), self.height - h)
                box = (x0, y0, x0 + w, y0 + h)
                cost = LABEL_WEIGHT * self.label_overlap(box)
                if use_ink:
                    ink = self.ink_pixels(box)
                    cost += ink if ink > free_ink else 0.0
                if cost == 0.0:
                    self._add(box)
                    return box
                if best is None or cost < best[0]:
                    best = (cost, box)
        if best is None:
            return None
        if not required and (self.label_overlap(best[1]) > 0 or self.ink_pixels(best[1]) > max_ink * w * h):
            return None
        self._add(best[1])
        return best[1]
