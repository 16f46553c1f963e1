"""Vehicles: compact rectangles that stand out from the surface they stand on.

1. Contrast: every pixel's largest channel difference from the local surface colour (a median over
   a few metres on a coarse grid: a vehicle covers too little of the window to move it). Pixels
   darker than the surface by a cast shadow's ratio, with the surface's own hue, count as surface.
   The contrast is averaged to half resolution (which also thins painted bay and lane lines).
2. A small component tree: connected regions of ``contrast ≥ level`` are taken from the lowest level
   up. A region whose solid shape (gaps bridged, windscreen holes filled) has a vehicle's rotated
   rectangle — size, aspect and fill — is accepted at the lowest level where it is one, so it is
   whole; anything else is thresholded again, inside its own box, at the next level, where touching
   neighbours and attached kerbs come apart.
3. The class (car vs van/truck) follows the rectangle's length and width in metres; the colour comes
   from the full-resolution pixels of the rectangle's core.

Kernel sizes are metres through the ground sample distance. No palette value appears here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import u8
from services.perception.blobs import blob_from_mask
from services.perception.colors import name_pixels
from services.perception.projection import Blob
from shared.schemas.vocab import ObjectClass

Mask = NDArray[np.uint8]


@dataclass(frozen=True)
class VehicleParams:
    surface_window_m: float = 10.0  # median window of the surface model
    line_open_m: float = 0.0  # grey opening of the contrast (0: off; it erodes thin grey cars more than it helps)
    shadow_ratio: tuple[int, int] = (48, 86)  # % of the surface brightness a cast shadow keeps
    shadow_spread: int = 12  # a shadow darkens every channel alike (max − min channel change)
    levels: tuple[int, ...] = (22, 30, 40, 54, 72, 95)
    car_length_m: tuple[float, float] = (3.2, 5.5)
    van_length_m: tuple[float, float] = (5.5, 12.5)
    car_width_m: tuple[float, float] = (1.3, 2.5)
    van_width_m: tuple[float, float] = (1.9, 2.8)
    min_aspect: float = 1.6
    min_fill: float = 0.7  # solid area / rotated-rectangle area
    van_min_fill: float = 0.8  # vans/trucks are plain boxes; kerb and pavement pieces are not quite
    core: float = 0.7  # fraction of the rectangle used for colour
    end_gap_m: float = 0.4  # probes start this far beyond each end of a candidate …
    end_probe_m: float = 1.2  # … and reach this much further
    strip_ratio: float = 0.7  # both ends at least this bright (relative to inside): a strip


@dataclass(frozen=True)
class VehicleRect:
    cx: float  # centre, full-resolution pixels
    cy: float
    length: float  # full-resolution pixels
    width: float
    angle: float  # degrees, OpenCV box convention for (length, width)
    label: ObjectClass
    score: float


def surface_contrast(frame: NDArray[np.uint8], gsd: float, p: VehicleParams) -> NDArray[np.uint8]:
    """Full-resolution contrast against the local surface, shadows and painted lines removed."""
    n = frame.shape[0]
    grid = max(5, round(n * gsd * 5 / p.surface_window_m))  # a 5×5 median on cells of window/5
    coarse = cv2.resize(frame, (grid, grid), interpolation=cv2.INTER_AREA)
    surface = cv2.resize(cv2.medianBlur(coarse, 5), (n, n), interpolation=cv2.INTER_LINEAR)
    diff = cv2.absdiff(frame, surface)
    hi = cv2.max(cv2.max(diff[..., 0], diff[..., 1]), diff[..., 2])
    lo = cv2.min(cv2.min(diff[..., 0], diff[..., 1]), diff[..., 2])
    darker = cv2.compare(frame, cv2.add(surface, 3), cv2.CMP_LE)
    all_darker = cv2.min(cv2.min(darker[..., 0], darker[..., 1]), darker[..., 2])
    total = frame.sum(axis=2, dtype=np.int32)
    surf_total = surface.sum(axis=2, dtype=np.int32)
    lo_r, hi_r = p.shadow_ratio
    shadow = (
        (all_darker > 0)
        & (cv2.subtract(hi, lo) <= p.shadow_spread)
        & (total * 100 >= surf_total * lo_r)
        & (total * 100 <= surf_total * hi_r)
    )
    hi[shadow] = 0
    k = max(1, round(p.line_open_m / gsd))
    if k >= 2:
        hi = cv2.morphologyEx(hi, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))
    return u8(hi)


_CLOSE = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))


def _solid(crop: Mask) -> Mask:
    """The component with gaps bridged and holes filled (a windscreen is part of the car)."""
    padded = cv2.copyMakeBorder(crop, 2, 2, 2, 2, cv2.BORDER_CONSTANT, value=0)
    closed = cv2.morphologyEx(padded, cv2.MORPH_CLOSE, _CLOSE)
    outside = closed.copy()
    cv2.floodFill(outside, None, (0, 0), 1)
    return np.ascontiguousarray((u8(closed) | (1 - u8(outside)))[2:-2, 2:-2])


def _classify(length_m: float, width_m: float, p: VehicleParams) -> ObjectClass | None:
    if width_m <= 0 or length_m / width_m < p.min_aspect:
        return None
    if p.car_length_m[0] <= length_m < p.car_length_m[1] and p.car_width_m[0] <= width_m <= p.car_width_m[1]:
        return ObjectClass.CAR
    if p.van_length_m[0] <= length_m <= p.van_length_m[1] and p.van_width_m[0] <= width_m <= p.van_width_m[1]:
        return ObjectClass.VAN_TRUCK
    return None


def _continues(
    full: NDArray[np.uint8],
    centre: tuple[float, float],
    length: float,
    width: float,
    angle: float,
    g: float,
    p: VehicleParams,
) -> bool:
    """Does the contrast go on beyond *both* ends of the rectangle (a kerb or pavement strip)?"""
    a = np.radians(angle)
    ux, uy = np.cos(a), np.sin(a)
    vx, vy = -uy, ux
    d0, d1 = length / 2 + p.end_gap_m / g, length / 2 + (p.end_gap_m + p.end_probe_m) / g
    t = np.linspace(d0, d1, 4)
    s = np.linspace(-width / 4, width / 4, 3)
    tt, ss = np.meshgrid(t, s)
    inside = []
    ends = []
    for sign in (1.0, -1.0):
        xs = centre[0] + sign * tt * ux + ss * vx
        ys = centre[1] + sign * tt * uy + ss * vy
        ok = (xs >= 0) & (ys >= 0) & (xs < full.shape[1] - 0.5) & (ys < full.shape[0] - 0.5)
        vals = full[np.rint(ys[ok]).astype(int), np.rint(xs[ok]).astype(int)]
        ends.append(float(vals.mean()) if len(vals) else 0.0)
    tt2, ss2 = np.meshgrid(np.linspace(-length / 3, length / 3, 5), s)
    xs = np.clip(np.rint(centre[0] + tt2 * ux + ss2 * vx).astype(int), 0, full.shape[1] - 1)
    ys = np.clip(np.rint(centre[1] + tt2 * uy + ss2 * vy).astype(int), 0, full.shape[0] - 1)
    inside.append(float(full[ys, xs].mean()))
    return min(ends) >= p.strip_ratio * max(inside[0], 1.0)


def _walk(
    contrast: NDArray[np.uint8],
    allowed: Mask,
    x0: int,
    y0: int,
    level: int,
    g: float,
    p: VehicleParams,
    out: list[tuple[float, float, float, float, float, ObjectClass, float]],
    full: NDArray[np.uint8],
) -> None:
    if level >= len(p.levels):
        return
    binary = u8(cv2.threshold(contrast, p.levels[level] - 1, 1, cv2.THRESH_BINARY)[1]) & allowed
    count, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=4)
    min_px = p.car_length_m[0] * p.car_width_m[0] * p.min_fill / (g * g)
    max_side = p.van_length_m[1] / g * 1.1
    for i in range(1, count):
        x, y, w, h, area = (int(v) for v in stats[i])
        if area < min_px:
            continue  # it only shrinks further up
        crop = (labels[y : y + h, x : x + w] == i).astype(np.uint8)
        if max(w, h) <= max_side:
            solid = _solid(crop)
            (cx, cy), (rw, rh), angle = cv2.minAreaRect(cv2.findNonZero(solid))
            if rw < rh:
                rw, rh, angle = rh, rw, angle + 90.0
            length, width = rw + 1.0, rh + 1.0
            fill = float(solid.sum()) / (length * width)
            cls = _classify(length * g, width * g, p)
            if cls is not None and fill >= (p.van_min_fill if cls is ObjectClass.VAN_TRUCK else p.min_fill):
                centre = (cx + x + x0, cy + y + y0)
                if not _continues(full, centre, length, width, angle, g, p):
                    out.append((*centre, length, width, angle, cls, round(min(1.0, fill), 4)))
                    continue
        sub = np.where(crop > 0, contrast[y : y + h, x : x + w], 0).astype(np.uint8)
        _walk(sub, crop, x0 + x, y0 + y, level + 1, g, p, out, full)


def find_vehicle_rects(frame: NDArray[np.uint8], allowed: Mask, gsd: float, p: VehicleParams) -> list[VehicleRect]:
    n = frame.shape[0]
    m = n // 2
    factor = n / m
    contrast = u8(cv2.resize(surface_contrast(frame, gsd, p), (m, m), interpolation=cv2.INTER_AREA))
    if allowed.shape[0] != m:
        allowed = u8(cv2.resize(allowed, (m, m), interpolation=cv2.INTER_NEAREST))
    found: list[tuple[float, float, float, float, float, ObjectClass, float]] = []
    _walk(contrast, (allowed > 0).astype(np.uint8), 0, 0, 0, gsd * factor, p, found, contrast)
    return [
        VehicleRect((cx + 0.5) * factor - 0.5, (cy + 0.5) * factor - 0.5, ln * factor, wd * factor, ang, cls, score)
        for cx, cy, ln, wd, ang, cls, score in found
    ]


def rect_mask(rect: VehicleRect, size: int, shrink: float = 1.0) -> tuple[Mask, tuple[int, int]]:
    """The rectangle as a full-resolution mask crop and its (col, row) offset."""
    box = cv2.boxPoints(((rect.cx, rect.cy), (rect.length * shrink, rect.width * shrink), rect.angle))
    lo = np.maximum(np.floor(box.min(axis=0)).astype(int), 0)
    hi = np.minimum(np.ceil(box.max(axis=0)).astype(int), size - 1)
    mask = np.zeros((max(int(hi[1] - lo[1]) + 1, 1), max(int(hi[0] - lo[0]) + 1, 1)), dtype=np.uint8)
    cv2.fillConvexPoly(mask, np.round((box - lo) * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4)
    return mask, (int(lo[0]), int(lo[1]))


def find_vehicles(frame: NDArray[np.uint8], allowed: Mask, gsd: float, p: VehicleParams) -> list[Blob]:
    """Vehicle blobs in full-resolution pixel units; ``allowed`` is where vehicles may be (any scale)."""
    n = frame.shape[0]
    out: list[Blob] = []
    for rect in find_vehicle_rects(frame, allowed, gsd, p):
        mask, (ox, oy) = rect_mask(rect, n)
        if not mask.any():
            continue
        blob = blob_from_mask(
            mask,
            frame[oy : oy + mask.shape[0], ox : ox + mask.shape[1]],
            rect.label,
            rect.score,
            gsd=gsd,
            offset=(ox, oy),
        )
        if blob is None:
            continue
        core, (cx0, cy0) = rect_mask(rect, n, shrink=p.core)
        if core.any():
            pixels = frame[cy0 : cy0 + core.shape[0], cx0 : cx0 + core.shape[1]][core > 0]
            colour, confidence, _ = name_pixels(pixels)
            blob = replace(blob, color=colour, color_confidence=confidence)
        out.append(blob)
    return out
