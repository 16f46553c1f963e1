"""Colour naming: prototypes, shading, shadows, confidence."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.colors import name_pixels
from shared.schemas.vocab import Color

PAINTS = {
    Color.WHITE: (232, 232, 228),
    Color.BLACK: (28, 29, 32),
    Color.GRAY: (104, 106, 110),
    Color.SILVER: (170, 173, 178),
    Color.RED: (190, 30, 32),
    Color.DARK_RED: (110, 18, 26),
    Color.BLUE: (30, 70, 170),
    Color.GREEN: (40, 110, 55),
    Color.YELLOW: (225, 195, 40),
}


def _patch(rgb, n=200, noise=6.0, seed=0):
    rng = np.random.default_rng(seed)
    return np.clip(np.array(rgb, dtype=np.float64) + rng.normal(0, noise, (n, 3)), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("color", list(PAINTS))
def test_each_paint_gets_its_name(color):
    name, confidence, _ = name_pixels(_patch(PAINTS[color]))
    assert name is color
    assert 0.0 <= confidence <= 1.0


@pytest.mark.parametrize("color", [Color.RED, Color.BLUE, Color.WHITE, Color.YELLOW])
def test_a_partly_shadowed_object_keeps_its_colour(color):
    lit = _patch(PAINTS[color], 140)
    shade = (lit[:60].astype(np.float64) * 0.45).astype(np.uint8)  # 30 % in a cast shadow
    name, _, _ = name_pixels(np.concatenate([lit, shade]))
    assert name is color


def test_no_pixels_no_name():
    name, confidence, _ = name_pixels(np.zeros((0, 3), dtype=np.uint8))
    assert name is None and confidence == 0.0
