"""Colour names of segmented objects, robust to shading.

Pixels are compared in CIE L*a*b* with nearest named prototypes (the usual sRGB meaning of each
name, not any renderer's palette). Lightness is down-weighted because shade and sun change L* far
more than chroma, and the statistic is the median over the *lit* part of the mask (pixels at or
above the 40th lightness percentile): windscreens, roof edges and cast shadows are darker than the
paint and would otherwise pull the estimate toward gray or black.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from shared.schemas.vocab import Color

#: Typical sRGB of each colour name (what a person calls that colour on a car or a roof).
_SRGB: dict[Color, tuple[int, int, int]] = {
    Color.WHITE: (238, 238, 236),
    Color.SILVER: (180, 182, 186),
    Color.GRAY: (110, 110, 112),
    Color.BLACK: (28, 28, 30),
    Color.RED: (200, 32, 32),
    Color.DARK_RED: (112, 20, 26),
    Color.BLUE: (35, 75, 190),
    Color.LIGHT_BLUE: (125, 175, 225),
    Color.DARK_BLUE: (22, 30, 85),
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
_L_WEIGHT = 0.55  # shading moves L* much more than a*/b*
_LIT_PERCENTILE = 40.0


def rgb_to_lab(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """uint8 RGB (any shape …×3) → float L*a*b* (L in 0..100)."""
    flat = np.ascontiguousarray(rgb.reshape(-1, 1, 3), dtype=np.float32) / 255.0
    return np.asarray(cv2.cvtColor(flat, cv2.COLOR_RGB2Lab), dtype=np.float32).reshape(*rgb.shape[:-1], 3)


_PROTO = rgb_to_lab(np.array([_SRGB[c] for c in _NAMES], dtype=np.uint8))
_SCALE = np.array([np.sqrt(_L_WEIGHT), 1.0, 1.0], dtype=np.float32)
_PROTO_SCALED = _PROTO * _SCALE


def _median_rows(values: NDArray[np.float32]) -> NDArray[np.float32]:
    k = len(values) // 2
    return np.asarray(np.partition(values, k, axis=0)[k], dtype=np.float32)


def representative_lab(lab_pixels: NDArray[np.float32]) -> NDArray[np.float32]:
    """Median L*a*b* of the lit pixels (K×3 → 3)."""
    if len(lab_pixels) == 0:
        return np.zeros(3, dtype=np.float32)
    light = lab_pixels[:, 0]
    cut = np.partition(light, int(len(light) * _LIT_PERCENTILE / 100.0))[int(len(light) * _LIT_PERCENTILE / 100.0)]
    lit = lab_pixels[light >= cut]
    return _median_rows(lit if len(lit) else lab_pixels)


def name_lab(lab: NDArray[np.float32]) -> tuple[Color, float]:
    """Nearest colour name of one L*a*b* value and a confidence in [0, 1] (margin to the runner-up)."""
    d = np.linalg.norm(_PROTO_SCALED - lab * _SCALE, axis=1)
    order = np.argsort(d)
    best, second = float(d[order[0]]), float(d[order[1]])
    confidence = 1.0 - best / second if second > 0 else 1.0
    return _NAMES[int(order[0])], float(np.clip(confidence, 0.0, 1.0))


def name_pixels(rgb_pixels: NDArray[np.uint8]) -> tuple[Color | None, float, NDArray[np.float32]]:
    """Colour name, confidence and the representative L*a*b* of a set of RGB pixels (K×3)."""
    if len(rgb_pixels) == 0:
        return None, 0.0, np.zeros(3, dtype=np.float32)
    lab = representative_lab(rgb_to_lab(rgb_pixels))
    name, conf = name_lab(lab)
    return name, conf, lab
