"""Vectorised box statistics on an upright canvas: sums of any axis-aligned rectangles in O(1).

On the rotated canvas the objects are upright, so every test of a candidate (how much of it is in
the vehicle zone, what lies beyond its ends, how bright its core is) is the mean of an image over a
rectangle, answered for all candidates at once from one integral image.

A box and the four margins around it (:meth:`BoxSums.framed`) share their corner coordinates, so
they are read from one 4 × 4 grid of integral lookups instead of five separate box reads; and the
integral of an image's transpose is the transpose of its integral (:meth:`BoxSums.transposed`), so
reading boxes along both axes costs one integral image.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


class Framed(NamedTuple):
    """Means of a box and of the four margins beyond its ends (along u) and its sides (along v)."""

    inside: FloatArray
    end_lo: FloatArray
    end_hi: FloatArray
    side_lo: FloatArray
    side_hi: FloatArray


class BoxSums:
    """Rectangle sums of one single-channel image (any dtype)."""

    def __init__(self, image: NDArray[np.generic] | None = None, *, integral: FloatArray | None = None) -> None:
        if integral is None:
            assert image is not None, "BoxSums needs an image or its integral"
            integral = np.asarray(cv2.integral(np.ascontiguousarray(image), sdepth=cv2.CV_64F), dtype=np.float64)
        self._ii = integral
        self.h, self.w = int(integral.shape[0]) - 1, int(integral.shape[1]) - 1
        self._flat = np.ascontiguousarray(integral).ravel()

    def transposed(self) -> BoxSums:
        """The box sums of the transposed image, from the same integral (no second pass)."""
        return BoxSums(integral=np.ascontiguousarray(self._ii.T))

    def _cols(self, x: FloatArray) -> IntArray:
        """Pixel-edge coordinates → integral columns: round half up, clipped to the image."""
        return np.clip(x + 0.5, 0, self.w).astype(np.int64)

    def _rows(self, y: FloatArray) -> IntArray:
        return np.clip(y + 0.5, 0, self.h).astype(np.int64) * (self.w + 1)

    def _mean(self, xa: IntArray, xb: IntArray, ra: IntArray, rb: IntArray) -> FloatArray:
        ii = self._flat
        total = ii[rb + xb] - ii[ra + xb] - ii[rb + xa] + ii[ra + xa]
        area = (xb - xa) * ((rb - ra) // (self.w + 1))
        return np.where(area > 0, total / np.maximum(area, 1), 0.0)

    def mean(self, x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray) -> FloatArray:
        """Mean over [x0, x1) × [y0, y1) (pixel indices, clipped to the image; empty boxes give 0)."""
        return self._mean(self._cols(x0), self._cols(x1), self._rows(y0), self._rows(y1))

    def framed(self, x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray, margin: float) -> Framed:
        """Means of each box [x0, x1) × [y0, y1) and of its ``margin``-wide bands beyond x0, x1, y0, y1.

        The same numbers as five :meth:`mean` calls, from the shared corner coordinates.
        """
        xa, xb, xc, xd = self._cols(x0 - margin), self._cols(x0), self._cols(x1), self._cols(x1 + margin)
        ra, rb, rc, rd = self._rows(y0 - margin), self._rows(y0), self._rows(y1), self._rows(y1 + margin)
        ii = self._flat
        # column lookups on the box's two row lines, and the box's columns on the two margin rows
        b_a, b_b, b_c, b_d = ii[rb + xa], ii[rb + xb], ii[rb + xc], ii[rb + xd]
        c_a, c_b, c_c, c_d = ii[rc + xa], ii[rc + xb], ii[rc + xc], ii[rc + xd]
        a_b, a_c, d_b, d_c = ii[ra + xb], ii[ra + xc], ii[rd + xb], ii[rd + xc]
        stride = self.w + 1
        hv, ha, hd = (rc - rb) // stride, (rb - ra) // stride, (rd - rc) // stride
        wu, wa, wd = xc - xb, xb - xa, xd - xc

        def m(total: FloatArray, area: IntArray) -> FloatArray:
            return np.where(area > 0, total / np.maximum(area, 1), 0.0)

        return Framed(
            inside=m(c_c - b_c - c_b + b_b, wu * hv),
            end_lo=m(c_b - b_b - c_a + b_a, wa * hv),
            end_hi=m(c_d - b_d - c_c + b_c, wd * hv),
            side_lo=m(b_c - a_c - b_b + a_b, wu * ha),
            side_hi=m(d_c - c_c - d_b + c_b, wu * hd),
        )

    def area(self, x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray) -> FloatArray:
        xa = np.clip(np.rint(x0), 0, self.w)
        xb = np.clip(np.rint(x1), 0, self.w)
        ya = np.clip(np.rint(y0), 0, self.h)
        yb = np.clip(np.rint(y1), 0, self.h)
        return np.asarray(np.maximum(xb - xa, 0) * np.maximum(yb - ya, 0), dtype=np.float64)
