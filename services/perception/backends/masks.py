"""Pixel-level cues on the canvas, shared by the roof, vehicle and region stages.

- vegetation: chlorophyll green — a yellow-green hue, saturated. Painted green roofs are a bluer
  green and fall outside the hue band;
- edges: the largest channel gradient (colour edges count, a red car on grey asphalt has almost no
  luminance edge);
- long runs: pixels on a straight run of one colour along the street axes, longer than any vehicle
  (kerbs, pavements, carriageway edges);
- ground surfaces: large uniform patches (or long runs) — what a vehicle stands on.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import u8
from services.perception.backends.boxes import BoxSums
from services.perception.backends.canvas import Canvas

Mask = NDArray[np.uint8]


@dataclass(frozen=True)
class MaskParams:
    vegetation_hue: tuple[int, int] = (33, 62)  # OpenCV hue (0..180): 66°..124°
    vegetation_min_saturation: int = 70
    tree_max_value: int = 92  # crowns are darker than lawn (self-shadowed foliage)
    edge_level: int = 45  # max-channel |Sobel| of a boundary between two uniform patches
    run_m: float = 8.0
    run_tolerance: int = 24
    surface_area_m2: float = 7.0
    surface_side_m: float = 2.8
    #: the roof of the largest rigid road vehicle (12 × 2.6 m): a uniform patch at least this big is
    #: ground whatever its shape; a smaller one only when it is wider than a vehicle
    vehicle_roof_max_m2: float = 32.0


@dataclass(frozen=True)
class Masks:
    hsv: NDArray[np.uint8]
    vegetation: Mask  # 0/1
    tree: Mask  # 0/1, dark vegetation
    edge: NDArray[np.int16]  # gradient magnitude
    flat: Mask  # 0/1, valid and below the edge level

    @cached_property
    def value_sums(self) -> BoxSums:
        """Box sums of the HSV value: the roof shadow test and the vehicle ring test both read them."""
        return BoxSums(self.hsv[..., 2])


def compute_masks(canvas: Canvas, p: MaskParams) -> Masks:
    hsv = u8(cv2.cvtColor(canvas.rgb, cv2.COLOR_RGB2HSV))
    val = hsv[..., 2]
    lo, hi = p.vegetation_hue
    veg = cv2.inRange(hsv, (lo, p.vegetation_min_saturation, 0), (hi, 255, 255))
    veg = u8(cv2.bitwise_and(veg, veg, mask=canvas.valid))
    tree = u8(cv2.bitwise_and(veg, u8(cv2.threshold(val, p.tree_max_value, 255, cv2.THRESH_BINARY_INV)[1])))
    e = edges(canvas.rgb)
    flat = u8(cv2.bitwise_and(u8((e < p.edge_level).astype(np.uint8)), canvas.valid))
    return Masks(hsv, u8(veg // 255), u8(tree // 255), e, flat)


def edges(rgb: NDArray[np.uint8]) -> NDArray[np.int16]:
    """Largest absolute Sobel response over channels and directions (int16)."""
    gx = np.abs(np.asarray(cv2.Sobel(rgb, cv2.CV_16S, 1, 0), dtype=np.int16))
    gy = np.abs(np.asarray(cv2.Sobel(rgb, cv2.CV_16S, 0, 1), dtype=np.int16))
    m = np.maximum(gx, gy)
    return np.asarray(np.maximum(np.maximum(m[..., 0], m[..., 1]), m[..., 2]), dtype=np.int16)


def nonzero(mask: NDArray[np.bool_] | Mask) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """``np.nonzero`` of a 2-D 0/1 or boolean mask (rows, cols in row-major order), through OpenCV's scan."""
    m = mask.view(np.uint8) if mask.dtype == np.bool_ else mask
    pts = cv2.findNonZero(np.ascontiguousarray(m))
    if pts is None:
        empty = np.zeros(0, np.intp)
        return empty, empty
    xy = np.asarray(pts, dtype=np.intp).reshape(-1, 2)
    return xy[:, 1], xy[:, 0]


def extent(lab: NDArray[np.int32], v: NDArray[np.intp], n: int) -> NDArray[np.float64]:
    """Per label, max − min + 1 of the coordinates ``v`` of its pixels (0 for labels without any)."""
    lo = np.full(n, np.iinfo(np.int64).max)
    hi = np.full(n, -1)
    np.minimum.at(lo, lab, v)
    np.maximum.at(hi, lab, v)
    return np.asarray(np.where(hi >= 0, hi - lo + 1, 0), dtype=np.float64)


def long_runs(rgb: NDArray[np.uint8], run_px: int, tolerance: int) -> Mask:
    """Pixels on a straight horizontal or vertical run of ``run_px`` pixels of one colour (0/1)."""
    out = np.zeros(rgb.shape[:2], np.uint8)
    for shape in ((run_px, 1), (1, run_px)):
        line = cv2.getStructuringElement(cv2.MORPH_RECT, shape)
        spread = cv2.subtract(cv2.dilate(rgb, line), cv2.erode(rgb, line))
        worst = cv2.max(cv2.max(spread[..., 0], spread[..., 1]), spread[..., 2])
        centres = u8(cv2.threshold(worst, tolerance, 1, cv2.THRESH_BINARY_INV)[1])
        out |= u8(cv2.dilate(centres, line))
    return out


def component_areas(mask: Mask) -> tuple[NDArray[np.int32], NDArray[np.int64]]:
    """4-connected components of a 0/1 mask: (labels, pixel count per label).

    OpenCV's per-component statistics cost twice the labelling; a pixel count is one histogram.
    A per-label table is read back per pixel with ``np.take(table, labels)``, which costs half of
    ``table[labels]`` (fancy indexing) for the same array.
    """
    n, labels = cv2.connectedComponents(mask, connectivity=4)
    lab = np.asarray(labels, dtype=np.int32)
    return lab, np.bincount(lab.ravel(), minlength=n)


def ground_surfaces(canvas: Canvas, masks: Masks, p: MaskParams) -> Mask:
    """Large uniform patches and long uniform runs (0/1): the ground a vehicle stands on.

    A van's or a truck's roof is a uniform patch of several square metres too, so area alone does
    not make ground: a patch smaller than the largest vehicle roof is ground only when it is wider
    than ``surface_side_m`` (no road vehicle is wider than about 2.6 m). Width is read from the
    patch's second moments (√(12 λ_min), the short side of the rectangle with the same moments),
    so a van parked at an angle in a bay is as narrow as one parked along the street axes.
    """
    g = canvas.gsd
    labels, count = component_areas(masks.flat)
    area = count * g * g
    big = area >= p.vehicle_roof_max_m2
    # the width test decides the patches between 2 m² and a vehicle roof: their moments from their pixels
    mid = (area >= 2.0) & ~big
    mid[0] = False
    if mid.any():
        ys, xs = nonzero(np.take(mid, labels))
        lab = labels[ys, xs]
        small = (area >= p.surface_area_m2) & mid
        wide = moment_width(lab, xs, ys, len(count)) * g >= p.surface_side_m
        # below the area floor the old box test stands (a patch under 7 m² must also span 2.8 m)
        short = np.minimum(extent(lab, xs, len(count)), extent(lab, ys, len(count))) * g
        big |= (small & wide) | (mid & ~small & (short >= p.surface_side_m))
    big[0] = False
    surf = np.take(big.astype(np.uint8), labels)
    strips = long_runs(canvas.rgb, max(5, round(p.run_m / g)), p.run_tolerance)
    return u8(cv2.bitwise_or(surf, strips))


def moment_width(lab: NDArray[np.int32], xs: NDArray[np.intp], ys: NDArray[np.intp], n: int) -> NDArray[np.float64]:
    """Per label, the short side (pixels) of the rectangle with the same second moments as its pixels."""
    w = np.bincount(lab, minlength=n).astype(np.float64)
    safe = np.maximum(w, 1.0)
    x, y = xs.astype(np.float64), ys.astype(np.float64)
    mx, my = np.bincount(lab, x, n) / safe, np.bincount(lab, y, n) / safe
    sxx = np.bincount(lab, x * x, n) / safe - mx * mx
    syy = np.bincount(lab, y * y, n) / safe - my * my
    sxy = np.bincount(lab, x * y, n) / safe - mx * my
    lam = (sxx + syy) / 2.0 - np.sqrt(((sxx - syy) / 2.0) ** 2 + sxy * sxy)
    # + 1/12: a row of pixels is one pixel wide, not zero
    return np.asarray(np.sqrt(12.0 * (np.maximum(lam, 0.0) + 1.0 / 12.0)), dtype=np.float64)
