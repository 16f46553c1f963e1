"""Vehicles on the upright canvas: box seeds, a two-stage box fit, size names car or van/truck.

1. Evidence: the contrast against the nearest ground (:mod:`contrast`), 0 off the vehicle zone.
2. Seeds: local maxima of "mean contrast in a car-sized box minus the mean in thin strips along
   its long sides", in both orientations. The side strips lie where a parked neighbour's gap is,
   so a faint car between two bright ones still peaks at its own centre.
3. Fit, per seed and all seeds at once (box sums from one integral image): first the width and a
   shift across at a car's length, then the length and a shift along. A box scores its mean
   inside minus its margins beyond the ends and the sides — the best box is full and has empty
   margins, which a kerb strip or a paved patch does not.
4. Checks and names: enough contrast inside, ends that do not go on (strips), mostly object, in
   the zone; the length and width in metres — corrected for the one-pixel growth of the min/max
   pooling — make a car or a van/truck, or nothing. Overlapping boxes keep the best.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.backends.boxes import BoxSums
from services.perception.backends.canvas import Canvas
from services.perception.backends.masks import nonzero
from shared.schemas.vocab import ObjectClass

Mask = NDArray[np.uint8]
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

LENGTHS_M = (3.6, 4.0, 4.4, 4.8, 5.1, 5.4, 5.8, 6.3, 6.9, 7.6, 9.0, 10.5, 12.0)
WIDTHS_M = (1.4, 1.65, 1.9, 2.2, 2.5)
ACROSS = (-1.0, 0.0, 1.0)
ALONG = (-1.0, 0.0, 1.0)
_SEED_NMS = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class VehicleParams:
    seed_box_m: tuple[float, float] = (4.4, 1.7)
    side_m: float = 0.5
    seed_min: float = 13.0
    margin_m: float = 0.5
    min_inside: float = 20.0
    min_score: float = 15.0
    end_ratio: float = 0.55  # an end margin this bright (relative to inside) "goes on": a strip
    solid_level: float = 0.45
    min_solid: float = 0.6
    zone_min: float = 0.75
    pooling_growth_px: float = 1.0
    car_max_length_m: float = 5.5
    car_max_width_m: float = 2.5
    van_min_width_m: float = 1.85
    nms_overlap: float = 0.25
    min_structure: float = 0.4  # a box brighter than its ground needs glass this much darker than its body
    light_ratio: float = 0.72  # "brighter than its ground": median luminance above this fraction of the ring
    ring_px: float = 3.0
    dark_max_luminance: float = 50.0  # darker than this (median luminance 0..255) is paint, not shade
    dark_min_structure: float = 0.25


@dataclass(frozen=True)
class VehicleBoxes:
    """Upright boxes on the canvas: centre and full extents in canvas pixels."""

    cx: FloatArray
    cy: FloatArray
    length: FloatArray
    width: FloatArray
    horizontal: BoolArray  # long side along x
    label: list[ObjectClass]
    score: FloatArray

    def __len__(self) -> int:
        return len(self.cx)

    def take(self, idx: NDArray[np.intp]) -> VehicleBoxes:
        """The boxes at ``idx``, in that order."""
        return VehicleBoxes(
            self.cx[idx],
            self.cy[idx],
            self.length[idx],
            self.width[idx],
            self.horizontal[idx],
            [self.label[j] for j in idx.tolist()],
            self.score[idx],
        )

    def corners(self, i: int) -> FloatArray:
        """The four corners (x, y) of box ``i`` at the pixel edges."""
        return np.asarray(self.all_corners()[i], dtype=np.float64)

    def all_corners(self) -> FloatArray:
        """K×4×2: the corners of every box (clockwise from the top left, at the pixel edges)."""
        hw = np.where(self.horizontal, self.length, self.width) / 2.0
        hh = np.where(self.horizontal, self.width, self.length) / 2.0
        sx = np.array([-1.0, 1.0, 1.0, -1.0])
        sy = np.array([-1.0, -1.0, 1.0, 1.0])
        x = self.cx[:, None] + sx[None, :] * hw[:, None]
        y = self.cy[:, None] + sy[None, :] * hh[:, None]
        return np.asarray(np.stack([x, y], axis=2), dtype=np.float64)


def find_vehicles(canvas: Canvas, evidence: Mask, zone: Mask, p: VehicleParams) -> VehicleBoxes:
    g = canvas.gsd
    f = evidence.astype(np.float32)
    xs, ys, hz = _seeds(f, g, p)
    if not len(xs):
        return _empty()
    along_x = BoxSums(f)
    sums = (along_x, along_x.transposed())
    cx, cy, length, width, inside, score, ends = _fit(sums, xs, ys, hz, g, p)
    x0, x1, y0, y1 = _box(cx, cy, length, width, hz)
    in_zone = BoxSums(zone).mean(x0, y0, x1, y1)
    length = np.maximum(length - p.pooling_growth_px, 1.0)
    width = np.maximum(width - p.pooling_growth_px, 1.0)
    lm, wm = length * g, width * g
    car = (lm <= p.car_max_length_m) & (wm <= p.car_max_width_m)
    van = (lm > p.car_max_length_m) & (wm >= p.van_min_width_m)
    keep = (
        (inside >= p.min_inside)
        & (score >= p.min_score)
        & (ends < p.end_ratio * inside)
        & (in_zone >= p.zone_min)
        & (car | van)
    )
    # the solidity test reads pixels: only for the boxes that pass every box-sum test
    cand = np.nonzero(keep)[0]
    keep[cand] = _solid_fraction(f, x0[cand], y0[cand], x1[cand], y1[cand], p.solid_level * inside[cand]) >= p.min_solid
    idx = np.nonzero(keep)[0]
    idx = idx[np.argsort(-score[idx], kind="stable")]
    idx = idx[_nms(x0[idx], y0[idx], x1[idx], y1[idx], p.nms_overlap)]
    return VehicleBoxes(
        cx=cx[idx],
        cy=cy[idx],
        length=length[idx],
        width=width[idx],
        horizontal=hz[idx],
        label=[ObjectClass.CAR if c else ObjectClass.VAN_TRUCK for c in car[idx]],
        score=np.asarray(np.round(np.clip(score[idx] / np.maximum(inside[idx], 1.0), 0.05, 1.0), 4), np.float64),
    )


def _seeds(f: NDArray[np.float32], g: float, p: VehicleParams) -> tuple[FloatArray, FloatArray, BoolArray]:
    lk = max(3, round(p.seed_box_m[0] / g))
    wk = max(2, round(p.seed_box_m[1] / g))
    mk = max(1, round(p.side_m / g))
    out_x, out_y, out_h = [], [], []
    for horiz in (True, False):
        inside = cv2.boxFilter(f, -1, (lk, wk) if horiz else (wk, lk))
        side = np.asarray(cv2.boxFilter(f, -1, (lk, mk) if horiz else (mk, lk)), dtype=np.float32)
        off = (wk + mk + 1) // 2
        cs = _both_sides(side, off, axis=0 if horiz else 1)
        np.multiply(cs, np.float32(0.5), out=cs)
        np.subtract(inside, cs, out=cs)
        # candidates by threshold first (few), the 3 × 3 maximum test only at them
        ys, xs = _at_least_both(cs, p.seed_min, np.asarray(inside, dtype=np.float32), p.min_inside)
        top = cv2.dilate(cs, _SEED_NMS)
        peak = cs[ys, xs] >= top[ys, xs]
        xs, ys = xs[peak], ys[peak]
        out_x.append(xs)
        out_y.append(ys)
        out_h.append(np.full(len(xs), horiz))
    return (
        np.concatenate(out_x).astype(np.float64),
        np.concatenate(out_y).astype(np.float64),
        np.concatenate(out_h).astype(np.bool_),
    )


def _at_least_both(
    a: NDArray[np.float32], a_min: float, b: NDArray[np.float32], b_min: float
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(rows, cols) where a ≥ a_min and b ≥ b_min, in row-major order (``np.nonzero`` of the two tests).

    OpenCV thresholds are strict (>), so each bound is moved one float32 step down.
    """
    below = np.float32(-np.inf)
    ta = float(np.nextafter(np.float32(a_min), below))
    tb = float(np.nextafter(np.float32(b_min), below))
    both = cv2.bitwise_and(cv2.threshold(a, ta, 1, cv2.THRESH_BINARY)[1], cv2.threshold(b, tb, 1, cv2.THRESH_BINARY)[1])
    return nonzero(np.asarray(both, dtype=np.uint8))


def _both_sides(a: NDArray[np.float32], off: int, axis: int) -> NDArray[np.float32]:
    """a[i − off] + a[i + off] along ``axis``, wrapping at the ends (``np.roll`` both ways, summed)."""
    n = a.shape[axis]
    if 2 * off >= n:
        return np.asarray(np.roll(a, off, axis=axis) + np.roll(a, -off, axis=axis), dtype=np.float32)
    # the same sums along either axis, written in place: no transposed copies
    out = np.empty_like(a)

    def at(lo: int, hi: int) -> tuple[slice, ...]:
        return (slice(lo, hi),) if axis == 0 else (slice(None), slice(lo, hi))

    np.add(a[at(0, n - 2 * off)], a[at(2 * off, n)], out=out[at(off, n - off)])
    np.add(a[at(n - off, n)], a[at(off, 2 * off)], out=out[at(0, off)])
    np.add(a[at(n - 2 * off, n - off)], a[at(0, off)], out=out[at(n - off, n)])
    return out


def _box(
    cx: FloatArray, cy: FloatArray, length: FloatArray, width: FloatArray, horiz: BoolArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """[x0, x1) × [y0, y1) at pixel edges of boxes centred on pixel centres."""
    hw = np.where(horiz, length, width) / 2.0
    hh = np.where(horiz, width, length) / 2.0
    return cx - hw + 0.5, cx + hw + 0.5, cy - hh + 0.5, cy + hh + 0.5


def _score(
    sums: tuple[BoxSums, BoxSums],
    cx: FloatArray,
    cy: FloatArray,
    ln: FloatArray,
    wd: FloatArray,
    hz: BoolArray,
    m: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(score, inside mean, brighter end margin) of each box; ``sums`` of the image and of its transpose.

    A vertical box is a horizontal one on the transposed image, so each box is read once, along
    its own axis.
    """
    score, inside, ends = np.empty(len(cx)), np.empty(len(cx)), np.empty(len(cx))
    for img, sel, u, v in ((sums[0], hz, cx, cy), (sums[1], ~hz, cy, cx)):
        if not sel.any():
            continue
        cu, cv, lk, wk = u[sel], v[sel], ln[sel], wd[sel]
        u0, u1 = cu - lk / 2.0 + 0.5, cu + lk / 2.0 + 0.5
        v0, v1 = cv - wk / 2.0 + 0.5, cv + wk / 2.0 + 0.5
        ins, e1, e2, s1, s2 = img.framed(u0, v0, u1, v1, m)
        end = np.maximum(e1, e2)
        score[sel] = ins - 0.25 * (e1 + e2) - 0.25 * (s1 + s2) - 0.25 * np.maximum(end, np.maximum(s1, s2))
        inside[sel], ends[sel] = ins, end
    return score, inside, ends


def _fit(
    sums: tuple[BoxSums, BoxSums], xs: FloatArray, ys: FloatArray, hz: BoolArray, g: float, p: VehicleParams
) -> tuple[FloatArray, ...]:
    m = p.margin_m / g
    n = len(xs)
    rows = np.arange(n)
    # stage 1: width × shift across, at a car's length
    wv = np.repeat(np.array(WIDTHS_M) / g, len(ACROSS))[None, :]
    dv = np.tile(np.array(ACROSS), len(WIDTHS_M))[None, :]
    h1 = np.broadcast_to(hz[:, None], (n, wv.shape[1]))
    cx = np.where(h1, xs[:, None], xs[:, None] + dv)
    cy = np.where(h1, ys[:, None] + dv, ys[:, None])
    wk = np.broadcast_to(wv, cx.shape)
    sc, _, _ = _score(sums, cx.ravel(), cy.ravel(), np.full(cx.size, 4.4 / g), wk.ravel(), h1.ravel(), m)
    j = np.argmax(sc.reshape(n, -1), axis=1)
    width, cx1, cy1 = wk[rows, j], cx[rows, j], cy[rows, j]
    # stage 2: length × shift along
    lv = np.repeat(np.array(LENGTHS_M) / g, len(ALONG))[None, :]
    du = np.tile(np.array(ALONG), len(LENGTHS_M))[None, :]
    h2 = np.broadcast_to(hz[:, None], (n, lv.shape[1]))
    cx = np.where(h2, cx1[:, None] + du, cx1[:, None])
    cy = np.where(h2, cy1[:, None], cy1[:, None] + du)
    lk = np.broadcast_to(lv, cx.shape)
    wk = np.broadcast_to(width[:, None], cx.shape)
    sc, inside, ends = _score(sums, cx.ravel(), cy.ravel(), lk.ravel(), wk.ravel(), h2.ravel(), m)
    sc = sc.reshape(n, -1)
    j = np.argmax(sc, axis=1)
    # a long box only stands if it is van-wide; else the best car-length box (nose-to-nose pairs)
    car_len = lk[0] <= (p.car_max_length_m + p.pooling_growth_px * g) / g
    j_car = np.argmax(np.where(car_len[None, :], sc, -np.inf), axis=1)
    narrow = (width - p.pooling_growth_px) * g < p.van_min_width_m
    long_box = ~car_len[j]
    j = np.where(long_box & narrow, j_car, j)
    return (
        cx[rows, j],
        cy[rows, j],
        lk[rows, j],
        width,
        inside.reshape(n, -1)[rows, j],
        sc[rows, j],
        ends.reshape(n, -1)[rows, j],
    )


def _solid_fraction(
    img: NDArray[np.float32], x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray, level: FloatArray
) -> FloatArray:
    """Fraction of each box at or above its own level, all boxes at once (one padded gather)."""
    k = len(x0)
    if not k:
        return np.zeros(0)
    h, w = img.shape
    xa = np.clip(np.rint(x0), 0, w).astype(np.int64)
    xb = np.clip(np.rint(x1), 0, w).astype(np.int64)
    ya = np.clip(np.rint(y0), 0, h).astype(np.int64)
    yb = np.clip(np.rint(y1), 0, h).astype(np.int64)
    bw, bh = np.maximum(xb - xa, 0), np.maximum(yb - ya, 0)
    dx = np.arange(max(int(bw.max()), 1))
    dy = np.arange(max(int(bh.max()), 1))
    inside = (dy[None, :, None] < bh[:, None, None]) & (dx[None, None, :] < bw[:, None, None])
    rows = np.minimum(ya[:, None, None] + dy[None, :, None], h - 1)
    cols = np.minimum(xa[:, None, None] + dx[None, None, :], w - 1)
    hit = (img[rows, cols] >= level[:, None, None]) & inside
    n = bw * bh
    return np.where(n > 0, hit.sum(axis=(1, 2)) / np.maximum(n, 1), 0.0)


def _nms(x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray, overlap: float) -> NDArray[np.int64]:
    """Greedy suppression in the given order: a box overlapping a kept one by ``overlap`` of the
    smaller of the two goes."""
    area = (x1 - x0) * (y1 - y0)
    ix = np.clip(np.minimum(x1[:, None], x1[None, :]) - np.maximum(x0[:, None], x0[None, :]), 0, None)
    iy = np.clip(np.minimum(y1[:, None], y1[None, :]) - np.maximum(y0[:, None], y0[None, :]), 0, None)
    clash = ix * iy >= overlap * np.minimum(area[:, None], area[None, :])
    suppressed = np.zeros(len(x0), np.bool_)
    kept: list[int] = []
    for i in range(len(x0)):
        if suppressed[i]:
            continue
        kept.append(i)
        suppressed |= clash[i]
    return np.asarray(kept, dtype=np.int64)


def _empty() -> VehicleBoxes:
    z = np.zeros(0, np.float64)
    return VehicleBoxes(z, z, z, z, np.zeros(0, np.bool_), [], z)


#: positions along the axis (fractions of the length) where the structure profile is read
_PROFILE_U = np.linspace(-0.45, 0.45, 12)


def body_structure(frame: NDArray[np.uint8], canvas: Canvas, boxes: VehicleBoxes) -> tuple[FloatArray, FloatArray]:
    """(structure, brightness) of each box from the full-resolution frame.

    ``structure``: how much darker the darkest point of the centre line is than its median (glass
    across a car's body; a paved strip is uniform). ``brightness``: the median luminance, to be
    compared with the ground's.
    """
    k = len(boxes)
    if not k:
        return np.zeros(0), np.zeros(0)
    u = _PROFILE_U[None, :] * boxes.length[:, None]
    cx = np.where(boxes.horizontal[:, None], boxes.cx[:, None] + u, boxes.cx[:, None])
    cy = np.where(boxes.horizontal[:, None], boxes.cy[:, None], boxes.cy[:, None] + u)
    pts = canvas.frame_points(np.stack([cx.ravel(), cy.ravel()], axis=1))
    n = frame.shape[0]
    ij = np.clip(np.rint(pts).astype(np.int64), 0, n - 1)
    rgb = frame[ij[:, 1], ij[:, 0]].astype(np.float64).reshape(k, len(_PROFILE_U), 3)
    lum = rgb @ np.array([0.299, 0.587, 0.114])
    med = np.median(lum, axis=1)
    low = np.min(lum, axis=1)
    return (med - low) / np.maximum(med, 1.0), med


def plausible(
    frame: NDArray[np.uint8],
    canvas: Canvas,
    boxes: VehicleBoxes,
    value: BoxSums,
    p: VehicleParams,
    keep: BoolArray | None = None,
) -> NDArray[np.intp]:
    """The indices of the boxes that stand: light, featureless boxes are a paved strip or patch,
    not a vehicle.

    A vehicle brighter than the ground around it has dark glass across its body; a stretch of
    pavement, a driveway or a patio does not. A box darker than its ground is either black paint
    (very dark: black paint and tinted glass look alike from above) or a car with some structure;
    a uniform, only moderately dark box is a patch of shade. ``keep`` marks boxes kept whatever
    their structure: a van's long roof has its glass at one end only, often outside a box fitted
    short (:func:`vehicle_kinds.roof_runs`).
    """
    if not len(boxes):
        return np.zeros(0, np.intp)
    structure, bright = body_structure(frame, canvas, boxes)
    x0, x1, y0, y1 = _box(boxes.cx, boxes.cy, boxes.length + 2.0, boxes.width + 2.0, boxes.horizontal)
    r = p.ring_px
    sums = value  # of the HSV value
    a_out = sums.area(x0 - r, y0 - r, x1 + r, y1 + r)
    a_in = sums.area(x0, y0, x1, y1)
    total = sums.mean(x0 - r, y0 - r, x1 + r, y1 + r) * a_out - sums.mean(x0, y0, x1, y1) * a_in
    ring = total / np.maximum(a_out - a_in, 1.0)
    light = bright > p.light_ratio * ring
    # a box darker than its ground is black paint (very dark) or has some structure; a uniform,
    # only moderately dark box is a patch of shade
    dark_ok = (bright <= p.dark_max_luminance) | (structure >= p.dark_min_structure)
    ok = (~light & dark_ok) | (light & (structure >= p.min_structure))
    if keep is not None:
        ok |= keep
    return np.asarray(np.nonzero(ok)[0], np.intp)
