"""The working canvas: resolution by ground sample distance, street grid upright, exact mapping back."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from services.perception.backends.boxes import BoxSums
from services.perception.backends.canvas import TARGET_GSD_M, dominant_angle, make_canvas, working_factor


def _grid_image(angle_deg: float, size: int = 512) -> np.ndarray:
    """Light rectangles on asphalt, all at ``angle_deg`` (a street of parked cars)."""
    rng = np.random.default_rng(0)
    img = np.full((size, size, 3), 85, np.uint8)
    for k in range(-3, 4):
        c = (
            size / 2 + 40 * k * math.cos(math.radians(angle_deg)),
            size / 2 + 40 * k * math.sin(math.radians(angle_deg)),
        )
        box = cv2.boxPoints((c, (26.0, 10.0), angle_deg + 90.0))
        cv2.fillConvexPoly(img, np.round(box * 16).astype(np.int32), (205, 205, 200), lineType=cv2.LINE_AA, shift=4)
    return np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("angle", [0.0, 17.0, -30.0, 40.0])
def test_the_dominant_direction_is_found_modulo_90(angle):
    found, strength = dominant_angle(cv2.cvtColor(_grid_image(angle), cv2.COLOR_RGB2GRAY))
    assert strength > 0.2
    assert abs(math.remainder(found - angle, 90.0)) < 1.0


@pytest.mark.parametrize("angle", [0.0, 25.0, -35.0])
def test_the_canvas_makes_rectangles_upright_and_maps_back_exactly(angle):
    frame = _grid_image(angle)
    canvas = make_canvas(frame, gsd=0.195)
    assert canvas.factor == 2.0 and canvas.gsd == pytest.approx(0.39)
    gray = cv2.cvtColor(canvas.rgb, cv2.COLOR_RGB2GRAY)
    contours, _ = cv2.findContours((gray > 150).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    big = max(contours, key=cv2.contourArea)
    (_, _), (_, _), rect_angle = cv2.minAreaRect(big)
    assert min(abs(rect_angle % 90.0), 90.0 - abs(rect_angle % 90.0)) < 2.0  # upright
    # the centre of the frame's footprint on the canvas is the frame centre
    ys, xs = np.nonzero(canvas.valid)
    centre = canvas.frame_points(np.array([[xs.mean(), ys.mean()]]))[0]
    assert centre == pytest.approx([255.5, 255.5], abs=0.6)


@pytest.mark.parametrize(("side", "angle"), [(512, 25.0), (512, -35.0), (510, 0.0), (510, 17.0)])
def test_the_canvas_side_is_even_and_its_margin_lies_outside_the_frame(side, angle):
    """Half-resolution steps downstream need an even side (exact 2 × 2 blocks); an odd canvas
    gains a last row and column outside the frame, and the pixels it had do not move."""
    frame = cv2.resize(_grid_image(angle), (side, side), interpolation=cv2.INTER_AREA)
    canvas = make_canvas(frame, gsd=0.195)
    assert canvas.size % 2 == 0
    assert canvas.valid.shape == canvas.rgb.shape[:2] == canvas.lo.shape[:2] == canvas.hi.shape[:2]
    if angle == 0.0 and side // 2 % 2:  # an odd working side, not rotated: the frame as it was, plus a margin
        m = side // 2
        assert canvas.size == m + 1
        assert canvas.valid[:m, :m].all() and not canvas.valid[m].any() and not canvas.valid[:, m].any()
        assert np.array_equal(canvas.to_frame, [[2.0, 0.0, 0.5], [0.0, 2.0, 0.5]])


def test_the_working_factor_keeps_about_the_same_metres_per_pixel():
    for altitude in (20.0, 50.0, 80.0, 100.0):
        gsd = 2 * altitude / 512
        assert 0.6 * TARGET_GSD_M <= gsd * working_factor(gsd) <= 1.6 * TARGET_GSD_M


def test_block_minima_and_maxima_keep_thin_structures():
    frame = np.full((64, 64, 3), 200, np.uint8)
    frame[:, 31] = 20  # a one-pixel dark line
    canvas = make_canvas(frame, gsd=0.195)
    assert canvas.lo.min() == 20 and canvas.rgb.min() > 20 and canvas.hi.min() == 200


def test_box_sums_match_brute_force():
    rng = np.random.default_rng(3)
    img = rng.integers(0, 255, (40, 50)).astype(np.uint8)
    sums = BoxSums(img)
    x0, y0 = np.array([0.0, 3.0, 10.0, -5.0]), np.array([0.0, 7.0, 2.0, -5.0])
    x1, y1 = np.array([50.0, 9.0, 10.0, 4.0]), np.array([40.0, 20.0, 30.0, 3.0])
    got = sums.mean(x0, y0, x1, y1)
    for k in range(4):
        a, b = int(max(0, x0[k])), int(max(0, y0[k]))
        patch = img[b : int(y1[k]), a : int(x1[k])]
        assert got[k] == pytest.approx(patch.mean() if patch.size else 0.0)
