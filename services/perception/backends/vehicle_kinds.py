"""Car or van/truck: a vehicle's kind from its roof seen from above, not from its size alone.

Sizes of road vehicles (general knowledge, not fitted to any renderer): a car is about 3.6–5.1 m
long and 1.6–1.9 m wide, a van about 5–6.5 m × 1.9–2.2 m, a rigid truck from about 6.5 m to 12 m
and up to 2.6 m wide (the legal limit in most countries). Cars and vans overlap in length around
5 m, and a box fitted at a third of a metre a pixel cannot tell 4.9 from 5.3 m, so size names only
the vehicles that are clearly long and wide (:mod:`vehicles`).

The roof tells the rest. Seen from above a car is bonnet, windscreen, cabin roof, rear window and
boot: the stretch of paint through its middle, between the windscreen and the rear window, is its
cabin roof, about 1.2–2 m. A van or a truck is one long roof (3.5 m and more), as wide as the
vehicle, with its windscreen at the front end and the bonnet or cab beyond it. This holds for any
paint light enough for glass to show against it; a dark body is named by its size only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from services.perception.backends.canvas import Canvas
from services.perception.backends.vehicles import VehicleBoxes
from shared.schemas.vocab import ObjectClass

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]
_LUMA = np.array([0.299, 0.587, 0.114])
_ACROSS = np.array([-0.2, 0.0, 0.2])  # lines across the box (fractions of its width)
_ALONG_M = np.array([-0.3, 0.0, 0.3])  # lines along the roof where its width is read (metres)


@dataclass(frozen=True)
class KindParams:
    step_m: float = 0.2  # profile spacing along the axis (about a frame pixel at 50 m)
    reach_m: float = 2.5  # the profile runs this far beyond each end of the fitted box
    min_roof_m: float = 3.0  # a car's roof is 1.2–2 m between its windows, a van's 3.5 m or more
    min_roof_width_m: float = 1.4  # a van's roof is 1.6–1.9 m wide; a path or a kerb strip is narrower
    width_reach_m: float = 2.6  # the width is read this far to each side of the roof's axis (past a shaded half)
    min_body_luminance: float = 70.0  # a body darker than this hides its glass (0..255)
    same_paint: float = 0.2  # a sample is body when no channel differs more than this fraction of its luminance
    min_same: float = 14.0  # ... or than this many levels, for the noise of a dark body
    glass_m: float = 1.0  # a windscreen lies within this of one end of the roof
    glass_ratio: float = 0.55  # glass is at most this fraction of the body's luminance
    bonnet_m: float = 1.6  # ... and has paint beyond it (the bonnet, or a cab) within this of the roof's end
    bonnet_paint: float = 0.45  # bonnet paint: no channel differs from the body more than this fraction
    ground_step: float = 12.0  # ... and one differs from the ground beyond it by more than this (0..255)
    body_shade: tuple[float, float] = (0.25, 0.85)  # the body in a cast shadow keeps this fraction of each channel
    body_shade_spread: float = 0.15  # ... about the same fraction in every channel (a sky-lit shadow is a little blue)
    min_shaded_m: float = 0.6  # ... at least this wide: a blurred rim between paint and glass is no shade
    max_roof_width_m: float = 3.0  # lit and shaded paint together no wider than a truck (2.6 m) and the blur


@dataclass(frozen=True)
class Roofs:
    """Per box: the roof run through its centre (metres), the body's luminance, whether the run
    ends on both sides inside the profile (an object; a run to the profile's end is a strip), its
    width (metres) and whether one end is a windscreen."""

    run: FloatArray
    body: FloatArray
    bounded: BoolArray
    width: FloatArray
    glass: BoolArray

    def take(self, idx: IntArray) -> Roofs:
        return Roofs(self.run[idx], self.body[idx], self.bounded[idx], self.width[idx], self.glass[idx])

    def van_roof(self, p: KindParams) -> BoolArray:
        """A light body with a van's long, wide roof that ends on both sides, one end at a windscreen."""
        light = self.body >= p.min_body_luminance
        long_wide = (self.run >= p.min_roof_m) & (self.width >= p.min_roof_width_m)
        return np.asarray(light & long_wide & self.bounded & self.glass, np.bool_)


def _profiles(
    frame: NDArray[np.uint8],
    canvas: Canvas,
    cx: FloatArray,
    cy: FloatArray,
    horizontal: BoolArray,
    along_m: FloatArray,
    across_px: FloatArray,
) -> tuple[FloatArray, BoolArray]:
    """K×N×3 colours along each box's axis at ``along_m`` (metres from the centre), each the median
    of three lines ``across_px`` (K×3 canvas pixels) beside the axis, from the full-resolution frame; and
    K×N whether the sample lies in the frame (outside, a clipped read repeats the border)."""
    k = len(cx)
    u = along_m[None, None, :] / canvas.gsd
    u, v = np.broadcast_arrays(u, across_px[:, :, None])
    hz = horizontal[:, None, None]
    x = cx[:, None, None] + np.where(hz, u, v)
    y = cy[:, None, None] + np.where(hz, v, u)
    pts = np.rint(canvas.frame_points(np.stack([x.ravel(), y.ravel()], axis=1))).astype(np.int64)
    size = frame.shape[0]
    seen = ((pts >= 0) & (pts < size)).all(axis=1).reshape(k, -1, len(along_m)).all(axis=1)
    ij = np.clip(pts, 0, size - 1)
    lines = frame[ij[:, 1], ij[:, 0]].astype(np.float64).reshape(k, 3, len(along_m), 3)
    # the median of three: their sum less the largest and the smallest
    rgb = lines.sum(axis=1) - lines.max(axis=1) - lines.min(axis=1)
    return np.asarray(rgb, np.float64), np.asarray(seen, np.bool_)


def _masked_quantile(a: FloatArray, mask: BoolArray, q: float) -> FloatArray:
    """The ``q`` quantile (linear, as ``np.quantile``) of each row of ``a`` (K×N or K×N×C) over
    the samples ``mask`` (K×N) keeps, all rows at once; NaN for a row with none."""
    m = mask if a.ndim == 2 else mask[:, :, None]
    srt = np.sort(np.where(m, a, np.inf), axis=1)
    count = mask.sum(axis=1)
    pos = q * np.maximum(count - 1, 0)
    lo = np.floor(pos).astype(np.intp)
    hi = np.minimum(lo + 1, np.maximum(count - 1, 0))
    frac = pos - lo
    if a.ndim == 3:
        lo, hi, frac, count = lo[:, None], hi[:, None], frac[:, None], count[:, None]
    some = count > 0
    a_lo = np.where(some, np.take_along_axis(srt, lo[:, None], axis=1)[:, 0], 0.0)
    a_hi = np.where(some, np.take_along_axis(srt, hi[:, None], axis=1)[:, 0], 0.0)
    return np.asarray(np.where(some, a_lo + (a_hi - a_lo) * frac, np.nan), np.float64)


def _run_through(same: BoolArray, centre: int) -> tuple[IntArray, IntArray, BoolArray]:
    """(left, right, found): the first non-``same`` index on each side of the ``same`` sample
    nearest ``centre``, per row; ``found`` is False where a row has no ``same`` sample."""
    idx = np.arange(same.shape[1])
    c = np.argmin(np.where(same, np.abs(idx - centre)[None, :], len(idx)), axis=1)
    left = np.where(~same & (idx[None, :] < c[:, None]), idx[None, :], -1).max(axis=1)
    right = np.where(~same & (idx[None, :] > c[:, None]), idx[None, :], len(idx)).min(axis=1)
    return left, right, same[np.arange(len(c)), c]


def roof_runs(
    frame: NDArray[np.uint8], canvas: Canvas, boxes: VehicleBoxes, p: KindParams, ground: FloatArray
) -> Roofs:
    """The roof runs of the boxes (:class:`Roofs`), from the full-resolution frame.

    The profile runs along the box's axis, past its ends (a box fitted short still sees the whole
    vehicle), as the median of three lines across it. The body is the paint: the colour of the lit
    upper quartile of the luminance inside the box. The roof run is the stretch of body-coloured
    samples through the centre (or the body sample nearest to it): a car's cabin roof between its
    windscreen and rear window, a van's or truck's whole roof. Its width is the same stretch read
    across the run's middle, the body in a cast shadow included (:func:`_shaded_body`). ``ground``
    is the ground's colour at each box (K×3, :meth:`contrast.Contrast.ground`).
    """
    k = len(boxes)
    if not k:
        z, b = np.zeros(0, np.float64), np.zeros(0, np.bool_)
        return Roofs(z, z, b, z, b)
    g = canvas.gsd
    half = boxes.length * g / 2.0 + p.reach_m  # metres
    n = int(np.ceil(float(half.max()) / p.step_m))
    u_m = np.arange(-n, n + 1, dtype=np.float64) * p.step_m  # one grid for every box; each reads its own part
    rgb, seen = _profiles(
        frame, canvas, boxes.cx, boxes.cy, boxes.horizontal, u_m, _ACROSS[None, :] * boxes.width[:, None]
    )
    lum = rgb @ _LUMA  # K×N
    inside = np.abs(u_m)[None, :] <= (boxes.length * g / 2.0)[:, None]
    reach = (np.abs(u_m)[None, :] <= half[:, None]) & seen
    q = _masked_quantile(lum, inside, 0.75)
    pick = np.argmin(np.where(inside, np.abs(lum - q[:, None]), np.inf), axis=1)
    body = rgb[np.arange(k), pick]  # K×3
    tol = np.asarray(np.maximum(p.same_paint * q, p.min_same), np.float64)
    same = (np.abs(rgb - body[:, None, :]).max(axis=2) <= tol[:, None]) & reach
    left, right, found = _run_through(same, n)
    run = np.where(found, (right - left - 1) * p.step_m, 0.0)
    first = n - np.rint(half / p.step_m).astype(np.int64)  # the profile's ends for each box
    bounded = (left >= first) & (right <= 2 * n - first) & seen[np.arange(k), np.clip(left, 0, 2 * n)]
    bounded &= seen[np.arange(k), np.clip(right, 0, 2 * n)]
    width = _roof_width(frame, canvas, boxes, u_m, left, right, body, tol, ground, p)
    glass = _windscreen(rgb, lum, body, q, left, right, reach, ground, p)
    return Roofs(np.asarray(run, np.float64), np.asarray(q, np.float64), np.asarray(bounded), width, glass)


def _roof_width(
    frame: NDArray[np.uint8],
    canvas: Canvas,
    boxes: VehicleBoxes,
    u_m: FloatArray,
    left: IntArray,
    right: IntArray,
    body: FloatArray,
    tol: FloatArray,
    ground: FloatArray,
    p: KindParams,
) -> FloatArray:
    """The width (metres) of the body-coloured stretch across the middle of each roof run."""
    g = canvas.gsd
    mid = u_m[np.clip((left + right) // 2, 0, len(u_m) - 1)] / g  # canvas pixels along the axis
    cx = np.where(boxes.horizontal, boxes.cx + mid, boxes.cx)
    cy = np.where(boxes.horizontal, boxes.cy, boxes.cy + mid)
    m = int(np.ceil(p.width_reach_m / p.step_m))
    v_m = np.arange(-m, m + 1, dtype=np.float64) * p.step_m
    lines = np.broadcast_to(_ALONG_M[None, :] / g, (len(cx), len(_ALONG_M)))
    rgb, seen = _profiles(frame, canvas, cx, cy, ~boxes.horizontal, v_m, lines)
    same = (np.abs(rgb - body[:, None, :]).max(axis=2) <= tol[:, None]) & seen
    lo, hi, found = _run_through(same, m)
    lit = np.where(found, (hi - lo - 1) * p.step_m, 0.0)
    # the paint in shade widens the roof on one side, where it ends within the reach: dark ground
    # beside a light roof (asphalt beside a painted stripe) keeps about the same fraction of each
    # channel too, but it is the ground's colour, or runs on
    off_ground = np.abs(rgb - ground[:, None, :]).max(axis=2) > p.ground_step
    shaded = _shaded_body(rgb, body, p) & off_ground & seen
    idx = np.arange(shaded.shape[1])[None, :]
    r_end = np.where(~shaded & (idx >= hi[:, None]), idx, shaded.shape[1]).min(axis=1)
    l_end = np.where(~shaded & (idx <= lo[:, None]), idx, -1).max(axis=1)
    # ... and it ends at ground, not at more of the lit paint (the next stripe of a crossing)
    rows = np.arange(len(same))
    n = shaded.shape[1]
    ext_r = np.where((r_end < n) & ~same[rows, np.clip(r_end, 0, n - 1)], r_end - hi, 0)
    ext_l = np.where((l_end >= 0) & ~same[rows, np.clip(l_end, 0, n - 1)], lo - l_end, 0)
    ext = np.maximum(ext_r, ext_l) * p.step_m
    wide = lit + np.where(ext >= p.min_shaded_m, ext, 0.0)
    return np.asarray(np.where(found & (wide <= p.max_roof_width_m), wide, lit), np.float64)


def _shaded_body(rgb: FloatArray, body: FloatArray, p: KindParams) -> BoolArray:
    """K×N whether each sample is the body's paint in a cast shadow: every channel keeps about the
    same fraction of the lit body's, within a shadow's range.

    A building's or a tree's shadow often falls across a vehicle along its length: the lit part
    alone is a metre wide, narrower than any vehicle, while the shaded part is the same paint, only
    darker. Read across the roof, the roof then spans both.
    """
    ratio = rgb / np.maximum(body[:, None, :], 1.0)
    top, low = ratio.max(axis=2), ratio.min(axis=2)
    lo, hi = p.body_shade
    return np.asarray((low >= lo) & (top <= hi) & (top - low <= p.body_shade_spread), np.bool_)


def _windscreen(
    rgb: FloatArray,
    lum: FloatArray,
    body: FloatArray,
    q: FloatArray,
    left: IntArray,
    right: IntArray,
    reach: BoolArray,
    ground: FloatArray,
    p: KindParams,
) -> BoolArray:
    """Whether one end of each roof run is a windscreen: dark glass just beyond it, then paint.

    A cast shadow is as dark as glass (in strong sun, and under a blue sky as blue) and lies just
    beyond a vehicle's end too, but the ground follows it; a windscreen has the bonnet, or a
    truck's cab, beyond it. The bonnet is small and soft at a fifth of a metre a pixel, so it is
    told by being near the body's colour and not the ground's: the ground as the profile sees it
    past the bonnet (the reference colour where the profile ends sooner), not the reference alone,
    which averages pavement and carriageway.
    """
    n = lum.shape[1]
    idx = np.arange(n)[None, :]
    g_n = max(1, round(p.glass_m / p.step_m))
    b_n = max(g_n + 1, round(p.bonnet_m / p.step_m))
    dark = (lum <= p.glass_ratio * q[:, None]) & reach
    near_body = (np.abs(rgb - body[:, None, :]).max(axis=2) <= p.bonnet_paint * q[:, None]) & reach & ~dark
    lo, hi = left[:, None], right[:, None]
    # per end: the innermost dark sample near it, where the bonnet may be, where the ground is
    d_lo: IntArray = np.where(dark & (idx <= lo) & (idx > lo - g_n), idx, -1).max(axis=1)[:, None]
    d_hi: IntArray = np.where(dark & (idx >= hi) & (idx < hi + g_n), idx, n).min(axis=1)[:, None]
    ends = (
        (d_lo[:, 0] >= 0, (idx < d_lo) & (idx > lo - b_n), idx <= lo - b_n),
        (d_hi[:, 0] < n, (idx > d_hi) & (idx < hi + b_n), idx >= hi + b_n),
    )
    out = np.zeros(len(q), np.bool_)
    for has_dark, bonnet, past in ends:
        far: BoolArray = np.asarray(past & reach, np.bool_)
        far_rgb = np.where(np.asarray(far.any(axis=1), np.bool_)[:, None], _masked_quantile(rgb, far, 0.5), ground)
        off_ground = np.abs(rgb - far_rgb[:, None, :]).max(axis=2) > p.ground_step
        out |= has_dark & (near_body & off_ground & bonnet).any(axis=1)
    return out


def name_kinds(boxes: VehicleBoxes, roofs: Roofs, p: KindParams) -> VehicleBoxes:
    """Name each box by its roof (see the module docstring): a light body with a van's roof that
    ends at a windscreen is a van/truck, one with a car's short cabin roof a car (also when its box
    is long: two cars nose to nose); anything else keeps the name its size gave it."""
    if not len(boxes):
        return boxes
    light = roofs.body >= p.min_body_luminance
    van = roofs.van_roof(p).tolist()
    car = (light & (roofs.run < p.min_roof_m)).tolist()
    labels = [
        ObjectClass.VAN_TRUCK if v else (ObjectClass.CAR if c else lab)
        for lab, v, c in zip(boxes.label, van, car, strict=True)
    ]
    return replace(boxes, label=labels)
