"""Large classes on the upright canvas: tree crowns, green space, carriageways, parking lots.

- Trees: dark vegetation (self-shadowed foliage), opened by a metre; one detection per crown blob.
- Green space: the remaining vegetation (lawn), closed over mowing stripes and paths; blobs of
  park size.
- Carriageways and lots start from the paved ground: large low-chroma uniform patches that are
  not roofs, with their holes (markings, vehicles) closed. Streets are long: an opening with a
  line longer than any lot is wide keeps them, one band per direction, so a junction gives one
  detection per street. What is left and is large and compact is a lot if vehicles are parked in
  it, or open paving otherwise (not reported).

Kernel sizes are metres through the canvas resolution.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import i32, u8
from services.perception.backends.canvas import Canvas
from services.perception.backends.masks import Masks, component_areas, extent, nonzero
from shared.schemas.vocab import ObjectClass

Mask = NDArray[np.uint8]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RegionParams:
    tree_open_m: float = 1.0
    tree_min_m2: float = 5.0
    grass_close_m: float = 2.0
    ground_min_m2: float = 300.0
    paved_max_saturation: int = 60
    paved_min_patch_m2: float = 40.0
    paved_close_m: float = 3.0
    street_line_m: float = 24.0
    street_width_m: tuple[float, float] = (4.0, 16.0)
    street_min_m2: float = 120.0
    lot_min_m2: float = 150.0
    lot_min_side_m: float = 10.0
    lot_min_vehicles: int = 2
    simplify_px: float = 1.0
    max_points: int = 64


@dataclass(frozen=True)
class Region:
    """One region: its contour in canvas pixels (K×2, x y), centroid, area in canvas pixels."""

    label: ObjectClass
    contour: FloatArray
    cx: float
    cy: float
    area: float
    score: float


def _kernel(metres: float, g: float) -> NDArray[np.uint8]:
    k = max(1, round(metres / g))
    k += (k + 1) % 2
    return u8(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))


def _blobs(mask: Mask, label: ObjectClass, min_px: float, p: RegionParams, score: float) -> list[Region]:
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out: list[Region] = []
    for i in np.flatnonzero(_contour_areas(contours) >= 0.999 * min_px).tolist():  # most are specks
        c = contours[i]
        m = cv2.moments(c)
        if m["m00"] < min_px:
            continue
        eps = p.simplify_px
        poly = c
        while True:
            poly = cv2.approxPolyDP(c, eps, True)
            if len(poly) <= p.max_points:
                break
            eps *= 2.0
        if len(poly) < 3:
            continue
        out.append(
            Region(
                label,
                np.asarray(poly.reshape(-1, 2), dtype=np.float64),
                m["m10"] / m["m00"],
                m["m01"] / m["m00"],
                float(m["m00"]),
                score,
            )
        )
    return out


def _contour_areas(contours: Sequence[NDArray[Any]]) -> FloatArray:
    """The polygon area of every contour at once (the shoelace sum that ``cv2.moments`` gives as m00)."""
    if not contours:
        return np.zeros(0)
    pts = np.concatenate(contours).reshape(-1, 2).astype(np.float64)
    sizes = np.array([len(c) for c in contours])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    nxt = np.arange(len(pts)) + 1
    nxt[starts + sizes - 1] = starts  # each contour closes on its first point
    cross = pts[:, 0] * pts[nxt, 1] - pts[nxt, 0] * pts[:, 1]
    return np.asarray(np.abs(np.add.reduceat(cross, starts)) / 2.0, dtype=np.float64)


def _half(mask: Mask) -> Mask:
    """A 0/1 mask at half resolution (a pixel is set where most of its block is)."""
    h, w = mask.shape
    return u8(cv2.threshold(cv2.resize(mask * 255, (w // 2, h // 2), interpolation=cv2.INTER_AREA), 127, 1, 0)[1])


def find_regions(
    canvas: Canvas,
    masks: Masks,
    surface: Mask,
    roofs: Mask,
    vehicles: Mask,
    vehicle_centres: FloatArray,
    wanted: set[ObjectClass],
    p: RegionParams,
) -> list[Region]:
    """Regions, found at half the canvas resolution (they are metres to tens of metres across).

    ``vehicles`` marks the boxes of detected vehicles (0/1): they are part of the paving.
    """
    g = canvas.gsd * 2.0
    px2 = g * g
    out: list[Region] = []
    veg = _half(masks.vegetation)
    tree = _half(masks.tree)
    if ObjectClass.TREE_VEGETATION in wanted:
        trees = u8(cv2.morphologyEx(tree, cv2.MORPH_OPEN, _kernel(p.tree_open_m, g)))
        out += _blobs(trees, ObjectClass.TREE_VEGETATION, p.tree_min_m2 / px2, p, 0.6)
    if ObjectClass.GROUND in wanted:
        grass = cv2.bitwise_and(veg, 1 - tree)
        grass = u8(cv2.morphologyEx(grass, cv2.MORPH_CLOSE, _kernel(p.grass_close_m, g)))
        out += _blobs(grass, ObjectClass.GROUND, p.ground_min_m2 / px2, p, 0.6)
    if wanted & {ObjectClass.ROAD, ObjectClass.PARKING_LOT}:
        sat = masks.hsv[..., 1]
        low_chroma = _half(u8(cv2.threshold(sat, p.paved_max_saturation, 1, cv2.THRESH_BINARY_INV)[1]))
        paved = u8(cv2.bitwise_and(cv2.bitwise_and(_half(surface), low_chroma), 1 - veg))
        out += _paved(paved, _half(roofs), _half(vehicles), vehicle_centres / 2.0, wanted, g, p)
    # back to canvas pixels
    return [
        Region(r.label, r.contour * 2.0 + 0.5, r.cx * 2.0 + 0.5, r.cy * 2.0 + 0.5, r.area * 4.0, r.score) for r in out
    ]


def _paved(
    base: Mask,
    roofs: Mask,
    vehicles: Mask,
    vehicle_centres: FloatArray,
    wanted: set[ObjectClass],
    g: float,
    p: RegionParams,
) -> list[Region]:
    px2 = g * g
    base = u8(cv2.bitwise_and(base, 1 - roofs))
    labels, count = component_areas(base)
    big = (count * px2 >= p.paved_min_patch_m2).astype(np.uint8)
    big[0] = 0
    paved = cv2.bitwise_or(np.take(big, labels), vehicles)
    paved = u8(cv2.morphologyEx(paved, cv2.MORPH_CLOSE, _kernel(p.paved_close_m, g)))
    paved = cv2.bitwise_and(paved, 1 - roofs)
    out: list[Region] = []
    line = max(3, round(p.street_line_m / g))
    streets = np.zeros(paved.shape, np.uint8)
    for shape in ((line, 1), (1, line)):
        band = u8(cv2.morphologyEx(paved, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_RECT, shape)))
        # a band is a street if it is street-wide across its direction
        lab, count = component_areas(band)
        large = count * px2 >= p.street_min_m2
        large[0] = False
        keep = np.zeros(len(count), np.uint8)
        if large.any():  # the width across the band's direction, of the large components only
            ys, xs = nonzero(np.take(large, lab))
            w_m = extent(lab[ys, xs], ys if shape[0] > 1 else xs, len(count)) * g
            keep[(w_m >= p.street_width_m[0]) & (w_m <= p.street_width_m[1]) & large] = 1
        street = np.take(keep, lab)
        streets = u8(cv2.bitwise_or(streets, u8(street)))
        if ObjectClass.ROAD in wanted:
            out += _blobs(street, ObjectClass.ROAD, p.street_min_m2 / px2, p, 0.6)
    if ObjectClass.PARKING_LOT in wanted:
        rest = cv2.bitwise_and(paved, 1 - u8(cv2.dilate(streets, np.ones((3, 3), np.uint8))))
        rest = u8(cv2.morphologyEx(rest, cv2.MORPH_OPEN, _kernel(p.lot_min_side_m / 2.0, g)))
        for r in _blobs(rest, ObjectClass.PARKING_LOT, p.lot_min_m2 / px2, p, 0.6):
            if _vehicles_inside(r.contour, vehicle_centres) >= p.lot_min_vehicles:
                out.append(r)
    return out


def _vehicles_inside(contour: FloatArray, centres: FloatArray) -> int:
    if not len(centres):
        return 0
    poly = i32(np.rint(contour)).reshape(-1, 1, 2)
    return sum(1 for x, y in centres if cv2.pointPolygonTest(poly, (float(x), float(y)), False) >= 0)
