"""The canvas's light normalisation: leaves the reference light alone, brings other light back to it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.perception.backends.canvas import TARGET_GSD_M, Canvas, make_canvas
from services.perception.backends.exposure import LightParams, light_gains, normalise_light
from services.perception.colors import grey_world_gains
from services.perception.tools.relight import Light, lights

PARAMS = LightParams()
LUMA = np.array([0.2126, 0.7152, 0.0722])


def _linear(v: np.ndarray) -> np.ndarray:
    x = np.asarray(v, dtype=np.float64) / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def _reference_scene(size: int = 128) -> np.ndarray:
    """Grey surfaces in the reference cast, their 75th-percentile luminance at the reference level."""
    rng = np.random.default_rng(3)
    # luminances spread so that the 75th percentile is the reference and the darkest 5 % are black enough
    luma = rng.uniform(0.02, PARAMS.reference / 0.8, size * size)
    tint = 1.0 / np.asarray(PARAMS.reference_gains)
    tint /= tint @ LUMA
    lin = np.clip(luma[:, None] * tint[None, :], 0.0, 1.0)
    enc = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    return np.rint(255 * enc).astype(np.uint8).reshape(size, size, 3)


def _canvas(frame: np.ndarray) -> Canvas:
    return make_canvas(frame, TARGET_GSD_M)  # one frame pixel a canvas pixel


def _level(canvas: Canvas) -> float:
    lin = _linear(canvas.rgb[canvas.valid > 0])
    return float(np.percentile(lin @ LUMA, 75))


def test_the_reference_light_and_a_disabled_normalisation_change_nothing():
    canvas = _canvas(_reference_scene())
    assert normalise_light(canvas, PARAMS) is canvas
    off = _canvas(lights()["exposure-0.5"].transform()(_reference_scene()))
    assert normalise_light(off, dataclasses.replace(PARAMS, enabled=False)) is off


def test_a_darker_exposure_is_brought_back_to_the_tuned_range():
    scene = _reference_scene()
    dark = _canvas(Light("exposure-0.35", (0.35, 0.35, 0.35)).transform()(scene))
    fixed = normalise_light(dark, PARAMS)
    lowest = PARAMS.reference / (1.0 + PARAMS.dead_band)
    assert _level(dark) < 0.7 * lowest
    assert _level(fixed) == pytest.approx(lowest, rel=0.05)  # to the edge of the tuned range, not beyond
    assert fixed.rgb.dtype == np.uint8
    # one monotone table for means, minima and maxima: their order is kept
    assert (fixed.lo <= fixed.rgb).all() and (fixed.rgb <= fixed.hi).all()


def test_a_warm_cast_is_balanced_back_to_the_reference_cast():
    scene = _reference_scene()
    warm = _canvas(lights()["warm-sun"].transform()(scene))
    fixed = normalise_light(warm, PARAMS)
    ref = np.asarray(PARAMS.reference_gains)
    before = grey_world_gains(warm.rgb, stride=2) / ref
    after = grey_world_gains(fixed.rgb, stride=2) / ref
    band = 1.0 + PARAMS.cast_band
    assert before.max() / before.min() > 2.0
    assert np.all(after <= band * 1.06) and np.all(after >= 1.0 / band / 1.06)  # clipping at the top moves it a little


def test_haze_is_taken_off_as_a_veil():
    scene = _reference_scene()
    hazy = _canvas(lights()["haze"].transform()(scene))
    _gains, veil = light_gains(hazy.rgb, hazy.valid, PARAMS)
    assert veil > 0.05
    fixed = normalise_light(hazy, PARAMS)
    darkest = float(np.percentile(_linear(fixed.rgb[fixed.valid > 0]).min(axis=1), 5))
    assert darkest < float(np.percentile(_linear(hazy.rgb[hazy.valid > 0]).min(axis=1), 5)) / 2
    assert darkest <= PARAMS.reference_dark * 1.5


def test_a_blank_canvas_is_left_alone():
    black = _canvas(np.zeros((64, 64, 3), np.uint8))
    assert normalise_light(black, PARAMS) is black


def test_one_table_for_every_channel_is_the_same_as_three():
    from services.perception.backends.exposure import _apply, channel_table

    img = np.random.default_rng(0).integers(0, 256, (40, 30, 3), dtype=np.uint8)
    table = channel_table(np.full(3, 1.7), np.full(3, -0.01))
    assert (_apply(table[:, :, :1].copy(), img) == _apply(table, img)).all()
