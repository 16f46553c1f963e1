"""How far each canvas pixel is from the ground it stands on — the evidence for vehicles.

The reference is the colour of the nearest ground surface (large uniform patches and long runs,
:func:`masks.ground_surfaces`): a local mean over surface pixels only, so objects on the surface
do not bias it however densely they are parked, and a car between a carriageway and a pavement is
compared with the ground around it rather than with a blend that includes itself. Where no surface
is near, a wider neighbourhood answers. Surface pixels get zero contrast by definition.

``light`` uses the block maxima of the downsampling and ``dark`` the block minima, so a thin
windscreen or a 0.6 m gap between two cars survives the half resolution. A darker pixel whose
channels all keep about the same fraction of the reference, within a cast shadow's range, is
ground in shade (contrast 0). One- and two-pixel light lines (painted bay and lane lines) are
opened away.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import u8
from services.perception.backends.canvas import Canvas

Mask = NDArray[np.uint8]
_SQUARE3 = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
_FAR_WEIGHT = 0.02  # how much the wide neighbourhood counts where the near one has surface


@dataclass(frozen=True)
class ContrastParams:
    window_m: float = 5.0  # neighbourhood of the surface reference
    far_window_m: float = 20.0  # where no surface is near
    shadow_ratio: tuple[float, float] = (0.42, 0.9)
    shadow_chroma: float = 0.09  # max spread of the per-channel ratios of a shadow


@dataclass(frozen=True)
class Contrast:
    evidence: Mask  # max(lighter, darker) than the nearest ground; 0 on the ground and off the zone
    near: NDArray[np.uint8]  # the ground colour near each pixel (3 channels)
    far: NDArray[np.uint8]  # the ground colour over a wide neighbourhood

    def ground(self, xs: NDArray[np.float64], ys: NDArray[np.float64]) -> NDArray[np.float64]:
        """The ground's colour (K×3, 0..255) near (xs, ys)."""
        h, w = self.near.shape[:2]
        xi = np.clip(np.rint(xs).astype(np.int64), 0, w - 1)
        yi = np.clip(np.rint(ys).astype(np.int64), 0, h - 1)
        return np.asarray(self.near[yi, xi], np.float64)

    def shade(self, xs: NDArray[np.float64], ys: NDArray[np.float64]) -> NDArray[np.float64]:
        """Illumination of the ground at (xs, ys) relative to the wide neighbourhood (≤ 1 in shade).

        A car parked in a building's shadow is lit like the ground under it; dividing its colour
        by this factor names the paint, not the shade.
        """
        h, w = self.near.shape[:2]
        xi = np.clip(np.rint(xs).astype(np.int64), 0, w - 1)
        yi = np.clip(np.rint(ys).astype(np.int64), 0, h - 1)
        a = self.near[yi, xi].astype(np.float64)
        b = self.far[yi, xi].astype(np.float64)
        ratio = a.sum(axis=1) / np.maximum(b.sum(axis=1), 1.0)
        ca = a / np.maximum(a.sum(axis=1, keepdims=True), 1.0)
        cb = b / np.maximum(b.sum(axis=1, keepdims=True), 1.0)
        same_ground = np.abs(ca - cb).sum(axis=1) <= 0.06
        return np.where(same_ground, np.clip(ratio, 0.45, 1.0), 1.0)


def surface_contrast(canvas: Canvas, surface: Mask, zone: Mask, p: ContrastParams) -> Contrast:
    """Contrast against the nearest ground (see the module docstring); ``surface`` and ``zone`` are 0/1."""
    # the reference is smooth: it is averaged at half resolution and interpolated back
    size = canvas.size
    half = (max(1, size // 2), max(1, size // 2))
    g = canvas.gsd * size / half[0]
    masked = cv2.resize(cv2.bitwise_and(canvas.rgb, canvas.rgb, mask=surface), half, interpolation=cv2.INTER_AREA)
    weight = cv2.resize(surface.astype(np.float32), half, interpolation=cv2.INTER_AREA)
    win = max(3, round(p.window_m / g) | 1)
    far = max(3, round(p.far_window_m / g) | 1)
    num = cv2.boxFilter(masked, cv2.CV_32F, (win, win), normalize=False)
    den = cv2.boxFilter(weight, cv2.CV_32F, (win, win), normalize=False)
    num_far = cv2.boxFilter(masked, cv2.CV_32F, (far, far), normalize=False)
    den_far = cv2.boxFilter(weight, cv2.CV_32F, (far, far), normalize=False)
    far_small = cv2.divide(num_far, cv2.merge([cv2.max(den_far, 1e-3)] * 3), dtype=cv2.CV_8U)
    num = cv2.scaleAdd(num_far, _FAR_WEIGHT, num)
    den = cv2.max(cv2.scaleAdd(den_far, _FAR_WEIGHT, den), 1e-3)
    ref_small = cv2.divide(num, cv2.merge([den, den, den]), dtype=cv2.CV_8U)
    full = (size, size)
    ref8 = u8(cv2.resize(ref_small, full, interpolation=cv2.INTER_LINEAR))
    far8 = u8(cv2.resize(far_small, full, interpolation=cv2.INTER_LINEAR))
    some = u8(cv2.resize(u8((den_far >= 0.25).astype(np.uint8)), full, interpolation=cv2.INTER_NEAREST))
    # the largest channel through strided channel views: OpenCV copies a view for less than
    # ``cv2.split`` costs (the ratios below are cheaper from split planes, measured both ways)
    lt = cv2.subtract(canvas.hi, ref8)
    dk = cv2.subtract(ref8, canvas.lo)
    light = cv2.max(cv2.max(lt[..., 0], lt[..., 1]), lt[..., 2])
    dark = cv2.max(cv2.max(dk[..., 0], dk[..., 1]), dk[..., 2])
    # shade: every channel keeps about the same fraction of the reference, within a shadow's range
    lo = cv2.split(canvas.lo)
    rf = cv2.split(ref8)
    ratios = [cv2.divide(lo[c], rf[c], dtype=cv2.CV_32F) for c in range(3)]
    rmax = cv2.max(cv2.max(ratios[0], ratios[1]), ratios[2])
    rmin = cv2.min(cv2.min(ratios[0], ratios[1]), ratios[2])
    # inclusive float32 range tests (0/255), as numpy compares float32 with a Python bound
    shade = cv2.bitwise_and(
        cv2.bitwise_and(cv2.inRange(rmax, -np.inf, p.shadow_ratio[1]), cv2.inRange(rmin, p.shadow_ratio[0], np.inf)),
        cv2.inRange(cv2.subtract(rmax, rmin), -np.inf, p.shadow_chroma),
    )
    dark = cv2.bitwise_and(dark, cv2.bitwise_not(shade))
    light = cv2.morphologyEx(light, cv2.MORPH_OPEN, _SQUARE3)
    d = cv2.max(light, dark)
    keep = u8(cv2.bitwise_and(cv2.bitwise_and(zone, some), 1 - surface))  # all three are 0/1
    return Contrast(u8(cv2.bitwise_and(d, d, mask=keep)), ref8, far8)
