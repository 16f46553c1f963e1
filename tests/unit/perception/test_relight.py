"""The re-lightings of ``geonav perception eval --light``: physically what they claim, and safe on uint8."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.backends.exposure import channel_table, srgb_encode
from services.perception.tools.relight import A_XY, D75_XY, lights, parse_lights, von_kries
from shared.errors import InvalidInput

CODES = np.arange(256, dtype=np.uint8)
LUMA = np.array([0.2126, 0.7152, 0.0722])


def _linear(v: np.ndarray) -> np.ndarray:
    x = np.asarray(v, dtype=np.float64) / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def _frame(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (64, 64, 3), dtype=np.uint8)


def test_the_identity_changes_nothing():
    frame = _frame()
    assert lights()["none"].transform()(frame) is frame
    table = channel_table(np.ones(3))
    assert (table[:, 0, :] == CODES[:, None]).all()  # decode then encode is exact on every code


def test_exposure_halves_linear_values():
    out = lights()["exposure-0.5"].transform()(np.repeat(CODES[:, None, None], 3, axis=2))
    # within half a code step of the exact halving, everywhere on the scale
    step = np.gradient(_linear(CODES.astype(np.float64)))
    assert np.all(np.abs(_linear(out[:, 0, 0]) - 0.5 * _linear(CODES)) <= step / 2 + 1e-12)


@pytest.mark.parametrize("name", list(lights()))
def test_every_light_keeps_uint8_shape_and_order(name):
    frame = _frame(1)
    out = lights()[name].transform()(frame)
    assert out.dtype == np.uint8 and out.shape == frame.shape
    table = lights()[name].table()[:, 0, :].astype(int)
    assert (np.diff(table, axis=0) >= 0).all()  # monotone: no wrap-around, clipping only at the top


def test_von_kries_moves_the_white_and_keeps_its_luminance():
    warm, cool = von_kries(A_XY, 0.5), von_kries(D75_XY)
    assert warm @ LUMA == pytest.approx(1.0) and cool @ LUMA == pytest.approx(1.0)
    assert warm[0] > 1.0 > warm[2]  # a low sun: redder, less blue
    assert cool[2] > 1.0 > cool[0]  # sky light: bluer
    assert np.allclose(von_kries(A_XY, 0.0), 1.0)  # no way at all: no change


def test_haze_lifts_the_blacks_and_flattens_contrast():
    out = lights()["haze"].transform()(np.array([[[0, 0, 0], [255, 255, 255]]], dtype=np.uint8))
    black, white = _linear(out[0, 0, 0]), _linear(out[0, 1, 0])
    assert black > 0.1 and white < 1.0
    assert srgb_encode(np.array([0.0, 1.0])) == pytest.approx([0.0, 1.0])


def test_names_are_checked():
    assert [x.name for x in parse_lights("all")] == list(lights())
    assert [x.name for x in parse_lights("haze, none")] == ["haze", "none"]
    with pytest.raises(InvalidInput, match="unknown light"):
        parse_lights("dusk")
    with pytest.raises(InvalidInput):
        parse_lights(" , ")
