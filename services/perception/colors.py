"""Colour names of segmented objects, robust to shading.

Pixels are compared in CIE L*a*b* with nearest named prototypes (the usual sRGB meaning of each
name as seen from above in daylight — a "white" car seen from a drone is rarely brighter than
225 — not any renderer's palette). Lightness is down-weighted because shade and sun change L* far
more than chroma, and the statistic is the median over the *lit* part of the sample (pixels at or
above the 40th lightness percentile): windscreens, roof edges and cast shadows are darker than the
paint and would otherwise pull the estimate toward gray or black.

:func:`name_samples` names many objects at once (K objects × S sample pixels, one colour
conversion, one sort); :func:`name_pixels` is the one-object form every backend can use, with the
same result, so colour names mean the same thing whichever backend produced them.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from shared.schemas.vocab import Color

#: Typical sRGB of each colour name (what a person calls that colour on a car or a roof).
_SRGB: dict[Color, tuple[int, int, int]] = {
    Color.WHITE: (225, 225, 223),
    Color.SILVER: (165, 167, 171),
    Color.GRAY: (100, 100, 102),
    Color.BLACK: (28, 28, 30),
    Color.RED: (200, 32, 32),
    Color.DARK_RED: (95, 16, 22),
    Color.BLUE: (35, 75, 190),
    Color.LIGHT_BLUE: (125, 175, 225),
    Color.DARK_BLUE: (18, 24, 70),
    Color.GREEN: (45, 135, 60),
    Color.YELLOW: (232, 205, 45),
    Color.ORANGE: (235, 125, 30),
    Color.BROWN: (115, 72, 40),
    Color.BEIGE: (215, 198, 160),
    Color.PINK: (235, 150, 180),
    Color.PURPLE: (115, 50, 145),
    Color.GOLD: (195, 160, 60),
}
_NAMES: tuple[Color, ...] = tuple(_SRGB)
_L_WEIGHT = 0.7  # shading moves L* more than a*/b*
_LIT_PERCENTILE = 40.0


def rgb_to_lab(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """uint8 RGB (any shape …×3) → float L*a*b* (L in 0..100)."""
    flat = np.ascontiguousarray(rgb.reshape(-1, 1, 3), dtype=np.float32) / 255.0
    return np.asarray(cv2.cvtColor(flat, cv2.COLOR_RGB2Lab), dtype=np.float32).reshape(*rgb.shape[:-1], 3)


_PROTO = rgb_to_lab(np.array([_SRGB[c] for c in _NAMES], dtype=np.uint8))
_SCALE = np.array([np.sqrt(_L_WEIGHT), 1.0, 1.0], dtype=np.float32)
_PROTO_SCALED = _PROTO * _SCALE


def representative_lab_batch(lab: NDArray[np.float32]) -> NDArray[np.float32]:
    """K×S×3 L*a*b* samples → K×3: per object, the median of its lit samples."""
    k, s, _ = lab.shape
    if s == 0:
        return np.zeros((k, 3), np.float32)
    light = lab[..., 0]
    cut_idx = int(s * _LIT_PERCENTILE / 100.0)
    cut = np.partition(light, cut_idx, axis=1)[:, cut_idx]
    lit = light >= cut[:, None]
    # per-channel median of the lit samples: unlit ones sort to the end, take the middle lit one
    mid = lit.sum(axis=1) // 2
    rows = np.arange(k)
    out = np.empty((k, 3), np.float32)
    for c in range(3):
        v = np.sort(np.where(lit, lab[..., c], np.inf), axis=1)
        out[:, c] = v[rows, mid]
    return out


def representative_lab(lab_pixels: NDArray[np.float32]) -> NDArray[np.float32]:
    """Median L*a*b* of the lit pixels (K×3 → 3)."""
    if len(lab_pixels) == 0:
        return np.zeros(3, dtype=np.float32)
    return np.asarray(representative_lab_batch(np.asarray(lab_pixels, dtype=np.float32)[None, :, :])[0], np.float32)


def name_lab_batch(lab: NDArray[np.float32]) -> tuple[list[Color], NDArray[np.float64]]:
    """Nearest colour name of each of K L*a*b* values, and a confidence in [0, 1] (runner-up margin)."""
    d = np.linalg.norm(_PROTO_SCALED[None, :, :] - (np.asarray(lab, np.float32) * _SCALE)[:, None, :], axis=2)
    order = np.argsort(d, axis=1)
    rows = np.arange(len(d))
    best = d[rows, order[:, 0]]
    second = d[rows, order[:, 1]]
    conf = np.clip(1.0 - best / np.maximum(second, 1e-9), 0.0, 1.0)
    return [_NAMES[int(i)] for i in order[:, 0]], np.asarray(conf, dtype=np.float64)


def name_lab(lab: NDArray[np.float32]) -> tuple[Color, float]:
    """Nearest colour name of one L*a*b* value and a confidence in [0, 1] (margin to the runner-up)."""
    names, conf = name_lab_batch(np.asarray(lab, np.float32)[None, :])
    return names[0], float(conf[0])


def name_samples(
    rgb: NDArray[np.uint8],
) -> tuple[list[Color], NDArray[np.float64], NDArray[np.float32], NDArray[np.float32]]:
    """K×S×3 RGB samples → (names, confidences, representative L*a*b* K×3, all samples in L*a*b*)."""
    lab = rgb_to_lab(rgb)
    rep = representative_lab_batch(lab)
    names, conf = name_lab_batch(rep)
    return names, conf, rep, lab


def name_pixels(rgb_pixels: NDArray[np.uint8]) -> tuple[Color | None, float, NDArray[np.float32]]:
    """Colour name, confidence and the representative L*a*b* of a set of RGB pixels (K×3)."""
    if len(rgb_pixels) == 0:
        return None, 0.0, np.zeros(3, dtype=np.float32)
    names, conf, rep, _ = name_samples(np.asarray(rgb_pixels, dtype=np.uint8)[None, :, :])
    return names[0], float(conf[0]), rep[0]
