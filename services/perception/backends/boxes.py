"""Vectorised box statistics on an upright canvas: sums of any axis-aligned rectangles in O(1).

On the rotated canvas the objects are upright, so every test of a candidate (how much of it is in
the vehicle zone, what lies beyond its ends, how bright its core is) is the mean of an image over a
rectangle, answered for all candidates at once from one integral image.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


class BoxSums:
    """Rectangle sums of one single-channel image (any dtype)."""

    def __init__(self, image: NDArray[np.generic]) -> None:
        self.h, self.w = int(image.shape[0]), int(image.shape[1])
        self._flat = np.asarray(cv2.integral(np.ascontiguousarray(image), sdepth=cv2.CV_64F), dtype=np.float64).ravel()

    def mean(self, x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray) -> FloatArray:
        """Mean over [x0, x1) × [y0, y1) (pixel indices, clipped to the image; empty boxes give 0)."""
        x = np.stack([x0, x1]) + 0.5  # + 0.5 then truncate: round half up
        y = np.stack([y0, y1]) + 0.5
        np.clip(x, 0, self.w, out=x)
        np.clip(y, 0, self.h, out=y)
        xi, yi = x.astype(np.int64), y.astype(np.int64)
        xa, xb, ya, yb = xi[0], xi[1], yi[0], yi[1]
        ii = self._flat
        stride = self.w + 1
        ra, rb = ya * stride, yb * stride
        total = ii[rb + xb] - ii[ra + xb] - ii[rb + xa] + ii[ra + xa]
        area = (xb - xa) * (yb - ya)
        return np.where(area > 0, total / np.maximum(area, 1), 0.0)

    def area(self, x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray) -> FloatArray:
        xa = np.clip(np.rint(x0), 0, self.w)
        xb = np.clip(np.rint(x1), 0, self.w)
        ya = np.clip(np.rint(y0), 0, self.h)
        yb = np.clip(np.rint(y1), 0, self.h)
        return np.asarray(np.maximum(xb - xa, 0) * np.maximum(yb - ya, 0), dtype=np.float64)
