"""The working canvas of the classical backend: one resolution in metres, streets axis-aligned.

Two normalisations make every later step simple and cheap:

- **scale**: the frame is area-averaged by an integer factor so one canvas pixel covers about
  ``target_gsd`` metres whatever the altitude (a car is always about 12 × 5 pixels), so kernels and
  thresholds are fixed numbers of pixels and an altitude of 20 m costs less than one of 100 m;
- **orientation**: urban scenes are "Manhattan-like" — streets, kerbs, plots, lots, parked cars and
  roof edges share one pair of perpendicular directions per view. The dominant direction is read
  off the gradient field (the 4θ-doubled angle average of all edges) and the canvas is rotated so
  it becomes the image axes. Rectangles are then upright: bounding boxes from connected-component
  statistics are their minimum-area rectangles, row profiles run along rows of cars, and box
  filters and rectangular kernels are exact. A view without a dominant direction is not rotated.

:class:`Canvas` maps canvas pixels back to full-resolution frame pixels (the projection to the
world happens there, through ``shared.geometry`` only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import f64, u8

TARGET_GSD_M = 0.39  # metres per canvas pixel (half resolution of a 512² frame at 50 m)
MIN_ORIENTATION_STRENGTH = 0.08  # below this 4θ-coherence the view has no dominant direction


@dataclass(frozen=True)
class Canvas:
    """One frame resampled and rotated; ``rgb`` is C×C×3, ``valid`` marks pixels inside the frame."""

    rgb: NDArray[np.uint8]  # block means
    lo: NDArray[np.uint8]  # block minima (thin dark structures survive the downsampling)
    hi: NDArray[np.uint8]  # block maxima (thin gaps between light objects survive it)
    valid: NDArray[np.uint8]  # 0/1
    gsd: float  # metres per canvas pixel
    factor: float  # frame pixels per working pixel
    angle_deg: float  # rotation applied (canvas = R(angle) · working)
    to_frame: NDArray[np.float64]  # 2×3 affine: canvas (x, y) → full-resolution frame (col, row)

    @property
    def size(self) -> int:
        return int(self.rgb.shape[0])

    def px(self, metres: float) -> float:
        return metres / self.gsd

    def frame_points(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        """Canvas (x, y) points (K×2) → full-resolution frame (col, row)."""
        a = self.to_frame
        return f64(pts @ a[:, :2].T + a[:, 2])


def working_factor(gsd: float, target: float = TARGET_GSD_M) -> int:
    """The integer downsampling that brings ``gsd`` closest to ``target`` from below or above."""
    return max(1, round(target / gsd))


def dominant_angle(gray: NDArray[np.uint8]) -> tuple[float, float]:
    """(angle in degrees in [−45, 45), coherence in [0, 1]) of the edges, modulo 90°.

    Each gradient votes for its direction with weight |g|²; raising g = gx + i·gy to the 4th power
    folds the four axis directions of a rectangle grid onto one (the doubled-angle trick, twice).
    """
    g = np.asarray(gray, dtype=np.float32)
    gx = np.asarray(cv2.Scharr(g, cv2.CV_32F, 1, 0), dtype=np.float32)
    gy = np.asarray(cv2.Scharr(g, cv2.CV_32F, 0, 1), dtype=np.float32)
    m2 = gx * gx + gy * gy
    re2 = gx * gx - gy * gy
    im2 = 2.0 * gx * gy
    inv = 1.0 / np.maximum(m2, 1e-6)
    re4 = float(np.sum((re2 * re2 - im2 * im2) * inv))
    im4 = float(np.sum(2.0 * re2 * im2 * inv))
    total = float(np.sum(m2))
    if total <= 0:
        return 0.0, 0.0
    angle = math.degrees(math.atan2(im4, re4)) / 4.0
    angle = (angle + 45.0) % 90.0 - 45.0
    return angle, math.hypot(re4, im4) / total


def block_extremes(crop: NDArray[np.uint8], k: int) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Per-channel minimum and maximum of each k × k block of ``crop`` (side a multiple of k).

    Rows first (k strided row views, one elementwise pass), then a 1 × k erosion / dilation
    read at every k-th column: the k² window of a full-resolution erosion is computed for the
    blocks only.
    """
    m = crop.shape[0] // k
    lo_rows, hi_rows = crop[0::k], crop[0::k]
    for i in range(1, k):
        lo_rows = u8(cv2.min(lo_rows, crop[i::k]))
        hi_rows = u8(cv2.max(hi_rows, crop[i::k]))
    line = np.ones((1, k), np.uint8)  # anchor k // 2: the window of column c is c − k // 2 … c − k // 2 + k − 1
    # column k·j + k // 2 of each row, j < m: the nearest-exact resize reads floor((j + ½)·k), a
    # strided numpy copy of 3-byte pixels costs several times more
    lo = u8(cv2.resize(cv2.erode(lo_rows, line), (m, m), interpolation=cv2.INTER_NEAREST_EXACT))
    hi = u8(cv2.resize(cv2.dilate(hi_rows, line), (m, m), interpolation=cv2.INTER_NEAREST_EXACT))
    return lo, hi


def make_canvas(frame: NDArray[np.uint8], gsd: float, *, target_gsd: float = TARGET_GSD_M) -> Canvas:
    """Resample ``frame`` (N×N RGB) to about ``target_gsd`` and rotate its streets upright."""
    n = int(frame.shape[0])
    k = working_factor(gsd, target_gsd)
    m = max(8, n // k)
    if k == 1:
        work = lo = hi = frame
    else:
        crop = frame[: m * k, : m * k]
        work = u8(cv2.resize(crop, (m, m), interpolation=cv2.INTER_AREA))
        lo, hi = block_extremes(crop, k)
    factor = float(k)
    small = u8(cv2.resize(work, (max(8, m // 2), max(8, m // 2)), interpolation=cv2.INTER_AREA))
    angle, strength = dominant_angle(u8(cv2.cvtColor(small, cv2.COLOR_RGB2GRAY)))
    if strength < MIN_ORIENTATION_STRENGTH or abs(angle) < 0.5:
        angle = 0.0
    theta = math.radians(angle)
    c_abs, s_abs = abs(math.cos(theta)), abs(math.sin(theta))
    size = math.ceil(m * (c_abs + s_abs)) if angle else m
    # canvas = R·(p − centre_w) + centre_c, R rotating by −angle so edges at `angle` become axes
    centre_w = (m - 1) / 2.0
    centre_c = (size - 1) / 2.0
    # an even side: every half-resolution step downstream (contrast reference, regions) is then
    # an exact 2 × 2 block, which OpenCV's area resampling does some twenty times faster than a
    # fractional one, and which maps back by exactly 2; the extra last row and column lie outside
    # the frame (``valid`` 0) and the sampling grid stays where it was
    side = size + size % 2
    dsize = (side, side)
    rot = f64(cv2.getRotationMatrix2D((centre_w, centre_w), angle, 1.0))
    rot[:, 2] += centre_c - centre_w
    if angle or side != m:  # rotated, or an odd side (the warp then pads the last row and column)
        rgb = u8(cv2.warpAffine(work, rot, dsize, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE))
        lo = u8(cv2.warpAffine(lo, rot, dsize, flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE))
        hi = u8(cv2.warpAffine(hi, rot, dsize, flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE))
        valid = u8(
            cv2.warpAffine(np.ones((m, m), np.uint8), rot, dsize, flags=cv2.INTER_NEAREST, borderValue=(0, 0, 0))
        )
    else:
        rgb = np.ascontiguousarray(work)
        lo, hi = np.ascontiguousarray(lo), np.ascontiguousarray(hi)
        valid = np.ones((m, m), np.uint8)
    inv = f64(cv2.invertAffineTransform(rot))  # canvas → working
    # working (x, y) → frame: (x + 0.5)·factor − 0.5
    to_frame = f64(np.vstack([inv[0] * factor, inv[1] * factor]))
    to_frame[:, 2] += 0.5 * factor - 0.5
    return Canvas(rgb, lo, hi, valid, gsd * factor, factor, angle, to_frame)
