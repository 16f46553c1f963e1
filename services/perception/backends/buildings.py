"""Roofs on the upright canvas: uniform patches between edges, facets merged, evidence of a roof.

1. Patches: outside vegetation the canvas is cut along colour edges; what remains are uniform
   patches — roof facets, flat roofs, paved patches, carriageways.
2. Facets: a pitched roof is two (gable) or four (hip) facets of one material lit differently.
   Neighbouring patches of the same chromaticity whose union is a house-sized upright rectangle
   are merged. Two neighbours of a terrace are not: their front facets side by side make a band
   more than twice as long as it is deep, which no single house is.
3. Roof or ground: a patch is a roof when it has a roofing colour that no paving has (terracotta,
   brick, tile, painted metal — saturated and not vegetation green), or is pitched (two or more
   facets of one material at clearly different brightness), or is a large flat block that stands
   up: a shadow falls beside it on the side every coloured roof of the view casts its shadow to
   (the sun direction is estimated per view from those sure roofs). A colour counts only where the
   patch is lit: a dark saturated patch is shade under a blue sky or a tree's shadow, kept out of
   the ground (and the vehicles' zone) but not reported as a building.
4. A patch inside a larger roof (a roof light, a plant unit) is part of it.

Sheds and other small roofs are too small for the patch stage (edges eat them at this
resolution); :func:`find_small_roofs` finds them as compact non-vegetation blobs in vegetation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.backends.boxes import BoxSums
from services.perception.backends.canvas import Canvas
from services.perception.backends.masks import Masks, component_areas, nonzero

Mask = NDArray[np.uint8]
FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class RoofParams:
    min_area_m2: float = 3.0
    max_area_m2: float = 4000.0
    min_side_m: float = 1.5
    min_fill: float = 0.6
    max_aspect: float = 7.0
    chroma_tolerance: float = 0.035  # normalised-rgb L1 distance of two facets of one roof
    house_max_side_m: float = 12.5
    house_max_aspect: float = 2.05
    merge_min_fill: float = 0.4  # hip facets are triangles: a pair fills half its box
    facet_min_m2: float = 2.0
    facet_contrast: float = 0.07  # lit and shaded facets differ at least this much in brightness
    facet_balance: float = 0.3  # the smallest facet of a pitched roof is at least this part of the largest
    roof_min_saturation: int = 62
    roofing_min_value: int = 55  # a roofing colour is told only this lit (HSV value of the patch's mean)
    vegetation_hue: tuple[int, int] = (33, 62)
    sure_min_saturation: int = 80
    band_m: float = 1.6
    min_shadow: float = 0.05
    flat_min_side_m: float = 3.5
    flat_min_area_m2: float = 16.0
    adjacency_px: int = 7
    hole_max_m2: float = 40.0
    fill_max_m2: float = 250.0  # the edge lines inside a sure roof up to this size are roof too


@dataclass(frozen=True)
class UprightBoxes:
    """Upright boxes in canvas pixels ([x0, x1) × [y0, y1)), their centroids and pixel areas."""

    x0: FloatArray
    y0: FloatArray
    x1: FloatArray
    y1: FloatArray
    cx: FloatArray
    cy: FloatArray
    area: FloatArray

    def __len__(self) -> int:
        return len(self.cx)


@dataclass(frozen=True)
class Roofs(UprightBoxes):
    """Roof boxes with their mean RGB, score and the mask of every accepted roof pixel."""

    rgb: FloatArray  # K×3
    score: FloatArray
    mask: Mask  # 0/1: every pixel of an accepted roof (its patches and the edges inside its box)


def find_roofs(canvas: Canvas, masks: Masks, p: RoofParams) -> Roofs:
    g = canvas.gsd
    rgb = canvas.rgb
    cand = cv2.bitwise_and(masks.flat, 1 - masks.vegetation)
    n, labels, stats, cents = cv2.connectedComponentsWithStats(cand, connectivity=4)
    if n <= 1:
        return _empty(canvas.size)
    # patch colours from every other pixel: a mean needs no more (patches under 4 px keep 0)
    sub = labels[::2, ::2].ravel()
    count = np.bincount(sub, minlength=n).astype(np.float64)
    # one histogram over (patch, channel) keys: the three channel sums of every patch at once
    keys = (sub[:, None] * 3 + np.arange(3)).ravel()
    sums_rgb = np.bincount(keys, weights=rgb[::2, ::2].ravel(), minlength=3 * n).reshape(n, 3)
    means = sums_rgb / np.maximum(count, 1.0)[:, None]
    st = stats.astype(np.float64)
    x0, y0, area = st[:, 0].copy(), st[:, 1].copy(), st[:, 4].copy()
    x1, y1 = x0 + st[:, 2], y0 + st[:, 3]
    cx, cy = cents[:, 0] * area, cents[:, 1] * area
    alive = area >= 0.5 * p.min_area_m2 / (g * g)
    alive[0] = False
    lum = means.mean(1)
    facet = area * g * g >= p.facet_min_m2
    own_sums, own_area = means * area[:, None], area.copy()
    roots = np.arange(n)
    pairs = _adjacent(np.asarray(labels, dtype=np.int32), alive, p.adjacency_px)
    if len(pairs):
        chroma = means / np.maximum(means.sum(1, keepdims=True), 1.0)
        ok = np.abs(chroma[pairs[:, 0]] - chroma[pairs[:, 1]]).sum(1) <= p.chroma_tolerance
        pairs = pairs[ok]
        pairs = pairs[np.argsort(-pairs[:, 2], kind="stable")]
        roots = _merge_facets(pairs, x0, y0, x1, y1, area, g, p)
        alive &= roots == np.arange(n)
    # every other figure of a merged roof is a sum, minimum or maximum over its members
    sums = _group(np.add, roots, own_sums, 0.0)
    cx, cy = _group(np.add, roots, cx, 0.0), _group(np.add, roots, cy, 0.0)
    nfac = _group(np.add, roots, facet.astype(np.int64), 0)
    vmin = _group(np.minimum, roots, np.where(facet, lum, np.inf), np.inf)
    vmax = _group(np.maximum, roots, np.where(facet, lum, -np.inf), -np.inf)
    amin = _group(np.minimum, roots, np.where(facet, own_area, np.inf), np.inf)
    amax = _group(np.maximum, roots, np.where(facet, own_area, 0.0), 0.0)
    means = sums / np.maximum(area, 1.0)[:, None]
    cx, cy = cx / np.maximum(area, 1.0), cy / np.maximum(area, 1.0)
    # pitched: facets of one material lit differently, and of comparable sizes (a ridge or hip
    # lines run through the middle; a shadow edge across a paved patch cuts it anywhere)
    pitched = (
        (nfac >= 2) & ((vmax - vmin) >= p.facet_contrast * np.maximum(vmax, 1.0)) & (amin >= p.facet_balance * amax)
    )
    w, h = x1 - x0, y1 - y0
    long_m, short_m = np.maximum(w, h) * g, np.minimum(w, h) * g
    # edge pixels inside the box are the roof's own lines (ridges, hips, rims): they count as roof
    inner_edges = BoxSums(cv2.bitwise_and(1 - masks.flat, canvas.valid)).mean(x0, y0, x1, y1) * w * h
    fill = np.minimum(area + inner_edges, w * h) / np.maximum(w * h, 1.0)
    area_m2 = area * g * g
    shape_ok = (
        alive
        & (area_m2 >= p.min_area_m2)
        & (area_m2 <= p.max_area_m2)
        & (short_m >= p.min_side_m)
        & (fill >= p.min_fill)
        & (long_m <= p.max_aspect * short_m)
    )
    hsv = cv2.cvtColor(np.clip(means, 0, 255).astype(np.uint8)[None, :, :], cv2.COLOR_RGB2HSV)[0].astype(np.int64)
    hue, sat, val = hsv[:, 0], hsv[:, 1], hsv[:, 2]
    green = (hue >= p.vegetation_hue[0]) & (hue <= p.vegetation_hue[1])
    coloured = (sat >= p.roof_min_saturation) & ~green
    shadow = _shadow_side(canvas, masks, x0, y0, x1, y1, shape_ok & coloured & (sat >= p.sure_min_saturation), p)
    flat_roof = (short_m >= p.flat_min_side_m) & (area_m2 >= p.flat_min_area_m2) & (shadow >= p.min_shadow)
    roof = shape_ok & (coloured | pitched | flat_roof)
    ids = np.nonzero(roof)[0]
    ids = ids[np.argsort(-area[ids], kind="stable")]
    ids = ids[_outermost(cx[ids], cy[ids], x0[ids], y0[ids], x1[ids], y1[ids])]
    lut = np.zeros(n, np.uint8)
    lut[ids] = 1
    mask = np.take(lut[roots], np.asarray(labels, dtype=np.int32))
    sure = ids[(coloured | pitched)[ids] & (area_m2[ids] <= p.fill_max_m2)]
    mask = _fill_boxes(mask, x0[sure], y0[sure], x1[sure], y1[sure], 1 - masks.flat)
    mask = _fill_holes(mask, p.hole_max_m2 / (g * g))
    score = np.where(coloured | pitched, 0.8, np.clip(0.5 + 2.0 * shadow, 0.5, 0.9))
    # a dark saturated patch (shade under a blue sky, a tree's shadow on the road) stays out of the
    # ground and the vehicle zone, but its colour is no evidence of a roof
    roofing = coloured & (val >= p.roofing_min_value)
    ids = ids[(roofing | pitched | flat_roof)[ids]]
    return Roofs(x0[ids], y0[ids], x1[ids], y1[ids], cx[ids], cy[ids], area[ids], means[ids], score[ids], mask)


def _merge_facets(
    pairs: IntArray,
    x0: FloatArray,
    y0: FloatArray,
    x1: FloatArray,
    y1: FloatArray,
    area: FloatArray,
    g: float,
    p: RoofParams,
) -> IntArray:
    """Greedy union of facet pairs (longest shared boundary first) while the union stays house-shaped.

    Each decision depends on the merges before it, so this one loop is sequential; it runs over
    plain Python numbers and only the pairs of one material. ``x0 … area`` are updated in place
    for the roots; the result is every patch's root.
    """
    parent = list(range(len(area)))
    bx0, by0, bx1, by1, ar = x0.tolist(), y0.tolist(), x1.tolist(), y1.tolist(), area.tolist()
    house, aspect, fill = p.house_max_side_m, p.house_max_aspect, p.merge_min_fill

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in pairs[:, :2].tolist():
        ra, rb = find(a), find(b)
        if ra == rb:
            continue
        ux0, uy0 = min(bx0[ra], bx0[rb]), min(by0[ra], by0[rb])
        ux1, uy1 = max(bx1[ra], bx1[rb]), max(by1[ra], by1[rb])
        w, h = ux1 - ux0, uy1 - uy0
        long_m, short_m = max(w, h) * g, min(w, h) * g
        ua = ar[ra] + ar[rb]
        if long_m > house or long_m > aspect * short_m or ua < fill * w * h:
            continue
        parent[rb] = ra
        bx0[ra], by0[ra], bx1[ra], by1[ra], ar[ra] = ux0, uy0, ux1, uy1, ua
    x0[:], y0[:], x1[:], y1[:], area[:] = bx0, by0, bx1, by1, ar
    return np.asarray([find(i) for i in range(len(parent))], dtype=np.int64)


def _group(op: np.ufunc, roots: IntArray, values: NDArray[Any], empty: float) -> NDArray[Any]:
    """``op`` (add, minimum, maximum) of ``values`` over each root's members, at the root's index."""
    out = np.full(values.shape, empty, dtype=values.dtype)
    op.at(out, roots, values)
    return out


def _outermost(
    cx: FloatArray, cy: FloatArray, x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray
) -> IntArray:
    """Indices (in the given order, largest first) of boxes whose centroid is in no earlier kept box."""
    inside = (
        (cx[:, None] > x0[None, :])
        & (cx[:, None] < x1[None, :])
        & (cy[:, None] > y0[None, :])
        & (cy[:, None] < y1[None, :])
    )
    inside &= np.tri(len(cx), k=-1, dtype=np.bool_)  # only earlier (larger) boxes count
    kept: NDArray[np.bool_] = np.asarray(~inside.any(axis=1), dtype=np.bool_)
    for i in np.nonzero(~kept)[0]:  # only boxes inside an earlier one need the sequential test
        kept[i] = not np.any(inside[i, :i] & kept[:i])
    return np.nonzero(kept)[0]


def _shadow_side(
    canvas: Canvas,
    masks: Masks,
    x0: FloatArray,
    y0: FloatArray,
    x1: FloatArray,
    y1: FloatArray,
    sure: BoolArray,
    p: RoofParams,
) -> FloatArray:
    """How much darker the band beside each box is on the view's shadow side (−1..1)."""
    sums = masks.value_sums
    bd = p.band_m / canvas.gsd
    left = sums.mean(x0 - bd, y0, x0 - 1, y1)
    right = sums.mean(x1 + 1, y0, x1 + bd, y1)
    top = sums.mean(x0, y0 - bd, x1, y0 - 1)
    bottom = sums.mean(x0, y1 + 1, x1, y1 + bd)
    vx = (left - right) / np.maximum(left + right, 1.0)  # > 0: darker on the right
    vy = (top - bottom) / np.maximum(top + bottom, 1.0)  # > 0: darker below
    if sure.sum() >= 2:
        sx, sy = float(np.median(vx[sure])), float(np.median(vy[sure]))
        norm = float(np.hypot(sx, sy))
        if norm >= 0.02:
            return np.asarray((vx * sx + vy * sy) / norm, dtype=np.float64)
    return np.asarray(np.maximum(np.abs(vx), np.abs(vy)), dtype=np.float64)


def _fill_boxes(mask: Mask, x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray, extra: Mask) -> Mask:
    """Add the ``extra`` pixels (edge lines) that lie inside each box."""
    out = mask.copy()
    for a, b, c, d in zip(x0.astype(int), y0.astype(int), x1.astype(int), y1.astype(int), strict=True):
        out[b:d, a:c] |= extra[b:d, a:c]
    return out


def _fill_holes(mask: Mask, max_px: float) -> Mask:
    """Add the small enclosed holes of ``mask`` (solar panels, roof lights, plant on a roof)."""
    h, w = mask.shape
    reach = np.zeros((h + 2, w + 2), np.uint8)
    reach[1:-1, 1:-1] = mask
    cv2.floodFill(reach, None, (0, 0), 1, flags=4)  # everything connected to the border
    holes = np.ascontiguousarray(1 - reach[1:-1, 1:-1])
    if not holes.any():
        return mask
    labels, count = component_areas(holes)
    small = (count <= max_px).astype(np.uint8)
    small[0] = 0
    return np.asarray(mask | np.take(small, labels), dtype=np.uint8)


#: up to this many (a, b) label pairs, pairs are counted in a dense histogram
_DENSE_PAIRS = 1 << 20


def _adjacent(labels: NDArray[np.int32], alive: BoolArray, reach: int) -> IntArray:
    """(a, b, count) for patches that come within ``reach`` pixels of each other.

    The smallest and the largest label in a ``reach``² window: where they differ, two patches
    face each other across an edge band (``count`` — how many pixels see both — is a boundary
    length).
    """
    n = int(labels.max()) + 1
    # OpenCV's morphology runs on 16-bit labels at twice the speed of float ones (exact below 2¹⁶)
    lab: NDArray[np.uint16] | NDArray[np.float32]
    if n < 2**16:
        big, lab = 2**16 - 1, labels.astype(np.uint16)
    else:
        big, lab = 2**24, labels.astype(np.float32)
    kernel = np.ones((reach, reach), np.uint8)
    hi = cv2.dilate(lab, kernel)
    background = lab.copy()
    background[labels == 0] = big
    lo = cv2.erode(background, kernel)
    sel = (lo < hi) & (lo < big)
    if not sel.any():
        return np.zeros((0, 3), np.int64)
    a = lo[sel].astype(np.int64)
    b = hi[sel].astype(np.int64)
    key = a * n + b
    if n * n <= _DENSE_PAIRS:  # a histogram over every (a, b) is cheaper than sorting the keys
        counts = np.bincount(key, minlength=n * n)
        uniq = np.flatnonzero(counts)
        cnt = counts[uniq]
    else:
        uniq, cnt = np.unique(key, return_counts=True)
    a, b = uniq // n, uniq % n
    keep = alive[a] & alive[b]
    return np.stack([a[keep], b[keep], cnt[keep]], 1)


def _empty(size: int) -> Roofs:
    z = np.zeros(0, np.float64)
    return Roofs(z, z, z, z, z, z, z, np.zeros((0, 3)), z, np.zeros((size, size), np.uint8))


# --- small roofs ------------------------------------------------------------------------------


@dataclass(frozen=True)
class SmallRoofParams:
    area_m2: tuple[float, float] = (2.2, 10.0)
    max_side_m: float = 3.8
    min_side_m: float = 1.2
    max_aspect: float = 1.8
    min_fill: float = 0.5
    ring_m: float = 1.0
    min_ring_vegetation: float = 0.6


class SmallRoofs(UprightBoxes):
    """Small roofs found by shape alone (no colour or score of their own)."""


def find_small_roofs(canvas: Canvas, masks: Masks, p: SmallRoofParams) -> SmallRoofs:
    """Garden sheds and other small roofs: compact non-vegetation blobs standing in vegetation."""
    g = canvas.gsd
    veg = masks.vegetation
    labels, count = component_areas(np.asarray(cv2.bitwise_and(canvas.valid, 1 - veg), dtype=np.uint8))
    count_m2 = count * g * g
    sized = (count_m2 >= p.area_m2[0]) & (count_m2 <= p.area_m2[1])
    sized[0] = False
    if not sized.any():
        return SmallRoofs(*([np.zeros(0)] * 7))
    # boxes and centroids of the shed-sized blobs only, from their own pixels
    ids = np.flatnonzero(sized)
    ys, xs = nonzero(np.take(sized, labels))
    lab = np.searchsorted(ids, labels[ys, xs])
    k = len(ids)
    x0, y0 = _lowest(lab, xs, k), _lowest(lab, ys, k)
    w, h = _lowest(lab, -xs, k) * -1.0 - x0 + 1.0, _lowest(lab, -ys, k) * -1.0 - y0 + 1.0
    area = count[ids].astype(np.float64)
    cx, cy = np.bincount(lab, weights=xs, minlength=k) / area, np.bincount(lab, weights=ys, minlength=k) / area
    long_m, short_m = np.maximum(w, h) * g, np.minimum(w, h) * g
    ok = (
        (long_m <= p.max_side_m)
        & (short_m >= p.min_side_m)
        & (long_m <= p.max_aspect * short_m)
        & (area >= p.min_fill * w * h)
    )
    x1, y1 = x0 + w, y0 + h
    r = p.ring_m / g
    sums = BoxSums(veg)
    outer_area = sums.area(x0 - r, y0 - r, x1 + r, y1 + r)
    inner_area = sums.area(x0, y0, x1, y1)
    outer = sums.mean(x0 - r, y0 - r, x1 + r, y1 + r) * outer_area
    inner = sums.mean(x0, y0, x1, y1) * inner_area
    ring = (outer - inner) / np.maximum(outer_area - inner_area, 1.0)
    ok &= ring >= p.min_ring_vegetation
    i = np.nonzero(ok)[0]
    return SmallRoofs(x0[i], y0[i], x1[i], y1[i], cx[i], cy[i], area[i])


def _lowest(lab: IntArray, v: NDArray[np.intp], n: int) -> FloatArray:
    """Per label 0 … n − 1, the smallest of the values ``v`` of its pixels."""
    out = np.full(n, np.iinfo(np.int64).max)
    np.minimum.at(out, lab, v)
    return out.astype(np.float64)
