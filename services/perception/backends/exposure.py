"""A canonical light for the detection stages: white balance, veil and exposure of the canvas.

The masks, roof and vehicle-contrast thresholds are numbers in sRGB values, so they hold only for
the light they were set under. Colour naming already undoes the illuminant for itself
(:func:`services.perception.colors.grey_world_gains`); this module does the same for detection,
once per frame and before any mask, so every later stage sees the frame in the light the
thresholds were set under (the *reference* light, that of the tuned renders):

- **white balance**: the von Kries gains of grey-world over the frame's near-neutral pixels
  (roads, pavements, concrete), the estimate colour naming uses, relative to the gains of the
  reference light (the tuned renders are not neutral);
- **veil**: haze and flare add light to every pixel (Koschmieder: ``I = J·t + A·(1 − t)``), so
  the darkest channel of the darkest pixels rises; its excess over the reference is taken off;
- **exposure**: one gain on every channel that maps a robust brightness of the near-neutral
  pixels, their 75th percentile of luminance, to :attr:`LightParams.reference`. Unlike the mean
  or the median (a frame of asphalt against one of pavement) it moves with the light and little
  with what is in view: its spread between frames of one tuned style is about ±15 %.

White balance and exposure correct only what lies outside a band around the reference, the
spread of the tuned renders (:func:`_outside_band`): frames like those the thresholds were set on
are left exactly as they are, any other light is brought just inside the band.

The whole correction is per channel and affine in linear RGB, so it is one 256-entry table per
channel applied with ``cv2.LUT`` to the canvas means, minima and maxima (the table is monotone, so
minima stay minima). The statistics read a strided sample of the canvas: a fraction of a
millisecond at 512².
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import u8
from services.perception.backends.canvas import Canvas
from services.perception.colors import grey_world_gains

Floats = NDArray[np.float64]

# IEC 61966-2-1 (sRGB) transfer function and the luminance row of its primaries.
_LUMA = np.array([0.2126, 0.7152, 0.0722])
_CODES = np.arange(256, dtype=np.float64) / 255.0
_LINEAR = np.where(_CODES <= 0.04045, _CODES / 12.92, ((_CODES + 0.055) / 1.055) ** 2.4)
_NEUTRAL_SPREAD = 0.06  # a near-neutral pixel's r, g, b shares lie this close to 1/3


@dataclass(frozen=True)
class LightParams:
    """How the canvas is brought to the reference light (see the module docstring).

    The reference values and bands are statistics of the tuned styles' frames (train/val worlds
    only); their provenance is in the tuning ledger.
    """

    enabled: bool = True
    white_balance: bool = True
    exposure: bool = True
    dehaze: bool = True
    #: the grey-world gains of the reference light: the tuned renders are not neutral, and the
    #: thresholds hold for the cast they were set under, so a frame is balanced to this cast
    reference_gains: tuple[float, float, float] = (0.862, 1.046, 1.045)
    #: relative distance of a channel's gain from the reference within which it is left alone
    #: (the spread of the tuned renders' casts)
    cast_band: float = 0.2
    #: the 75th percentile of near-neutral linear luminance under the reference light
    reference: float = 0.224
    #: relative distance from the reference within which the exposure is left alone
    dead_band: float = 0.5
    #: the 5th percentile of the darkest channel under the reference light: a frame's excess over
    #: it is a veil (haze, flare) and is taken off before the exposure is metered
    reference_dark: float = 0.06
    min_gain: float = 0.6
    max_gain: float = 2.5
    #: the statistics read about this many pixels along each side of the canvas (at least every
    #: ``stride``-th): about a thousand pixels, enough for a quantile, and cheap
    samples_per_side: int = 32
    stride: int = 4


def srgb_encode(lin: Floats) -> Floats:
    """Linear RGB in 0..1 → sRGB-encoded values in 0..1 (IEC 61966-2-1)."""
    x = np.clip(lin, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def channel_table(scale: Floats, offset: Floats | None = None) -> NDArray[np.uint8]:
    """The 256×1×3 ``cv2.LUT`` table of ``lin → scale·lin + offset`` per channel, in sRGB codes.

    Unit scale and zero offset give the identity table exactly (decode and encode are inverse
    within rounding), so a correction that finds nothing to correct changes no pixel.
    """
    add = np.zeros(3) if offset is None else np.asarray(offset, dtype=np.float64)
    lin = _LINEAR[:, None] * np.asarray(scale, dtype=np.float64)[None, :] + add[None, :]
    return u8(np.rint(255.0 * srgb_encode(lin)).reshape(256, 1, 3))


def light_gains(rgb: NDArray[np.uint8], valid: NDArray[np.uint8], params: LightParams) -> tuple[Floats, float]:
    """(per-channel linear gains (3,), veil) that bring ``rgb`` (pixels where ``valid``) to the reference light.

    The correction is ``lin → gains·(lin − veil)``. Which pixels are near neutral is judged with
    the full grey-world balance (the scene's own neutral), whatever part of it is applied.
    """
    s = max(1, params.stride, int(rgb.shape[0]) // params.samples_per_side)
    sample = rgb[::s, ::s][valid[::s, ::s] > 0]
    lin = _LINEAR[sample]
    usable = (lin @ _LUMA > 0.005) & (lin.max(axis=1) < 0.98)
    if usable.sum() < max(16, 0.05 * len(sample)):
        return np.ones(3), 0.0  # black, saturated or nothing in the frame: nothing to meter on
    neutral = grey_world_gains(sample[:, None, :], stride=1)
    wb = (
        _outside_band(neutral / np.asarray(params.reference_gains), params.cast_band)
        if params.white_balance
        else np.ones(3)
    )
    if not _a_light(wb):
        wb = np.ones(3)  # grey-world found content (a lawn made grey), not light
    veil = 0.0
    if params.dehaze:
        veil = max(0.0, _quantile((lin * wb).min(axis=1), 0.05) - params.reference_dark)
    if not params.exposure:
        return np.asarray(wb, dtype=np.float64), veil
    balanced = lin * neutral
    share = balanced / np.maximum(balanced.sum(axis=1, keepdims=True), 1e-9)
    luma = (lin * wb - veil) @ _LUMA
    near = usable & (np.abs(share - 1.0 / 3.0).max(axis=1) < _NEUTRAL_SPREAD)
    if near.sum() < 0.05 * len(sample):
        return np.asarray(wb, dtype=np.float64), veil  # nothing grey to meter on
    ratio = params.reference / max(_quantile(luma[near], 0.75), 1e-6)
    exposure = float(np.clip(_outside_band(np.array([ratio]), params.dead_band)[0], params.min_gain, params.max_gain))
    return np.asarray(wb * exposure, dtype=np.float64), veil


def _a_light(gains: Floats) -> bool:
    """Whether channel gains could undo a change of daylight or lamplight: green's between red's and blue's.

    Light sources lie along the blue–yellow (Planckian) axis, so undoing one moves red and blue
    apart with green between them. Gains that raise red and blue over green are grey-world turning
    a green frame (lawns, trees) grey.
    """
    r, g, b = (float(v) for v in np.log(gains))
    return min(r, b) - 0.02 <= g <= max(r, b) + 0.02


def _quantile(v: Floats, q: float) -> float:
    """The ``q`` quantile (nearest rank) by a partial sort: a fraction of np.percentile's cost."""
    k = min(len(v) - 1, max(0, round(q * (len(v) - 1))))
    return float(np.partition(v, k)[k])


def _outside_band(ratio: Floats, band: float) -> Floats:
    """The part of each ratio beyond ``1 ± band`` (in log): 1 inside, continuous at the edges.

    A correction to the edge of the band, not to its centre, leaves the light the thresholds were
    set under as it is and brings any other light just inside it, with no jump at the edge.
    """
    b = 1.0 + band
    return np.asarray(np.clip(ratio / b, 1.0, None) * np.clip(ratio * b, None, 1.0), dtype=np.float64)


def normalise_light(canvas: Canvas, params: LightParams) -> Canvas:
    """``canvas`` with its means, minima and maxima relit to the reference light (the same canvas when off)."""
    if not params.enabled:
        return canvas
    gains, veil = light_gains(canvas.rgb, canvas.valid, params)
    if veil == 0.0 and np.allclose(gains, 1.0, atol=2e-3):
        return canvas
    table = channel_table(gains, -veil * gains)
    relit = partial(_apply, table[:, :, :1].copy() if np.all(gains == gains[0]) else table)
    return dataclasses.replace(canvas, rgb=relit(canvas.rgb), lo=relit(canvas.lo), hi=relit(canvas.hi))


def _apply(table: NDArray[np.uint8], image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """``cv2.LUT`` of a 256×1×3 table, or of a 256×1×1 one on the rows as flat runs (about twice as fast)."""
    if table.shape[2] == 3:
        return u8(cv2.LUT(image, table))
    h, w = image.shape[:2]
    return u8(cv2.LUT(np.ascontiguousarray(image).reshape(h, w * 3), table)).reshape(h, w, 3)
