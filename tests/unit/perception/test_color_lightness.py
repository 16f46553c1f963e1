"""Lightness under shading and under a frame's exposure and flat light, on a published colour set.

White, silver, gray and black — and red / dark red, blue / dark blue — differ by lightness, which
shading and exposure move. The ISCC–NBS centroids (the test set of ``test_colors``, named by the
published names' vocabulary mapping, never by a renderer's palette) are rendered

- as curved bodies, lit fully on one side and falling off to a fraction of that light on the other
  (Lambert shading across a car's body or a roof turned from the sun), and
- in an aerial-like frame — the chart on a tenth of it, the rest neutral ground whose lightness
  spreads about a 15 % reflectance — under a changed exposure and under veiling light (a share of
  the frame's mean added everywhere, as haze or an overcast sky's flat light does).
"""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.colors import (
    ACHROMATIC,
    BODY_LIGHTNESS_QUANTILE,
    TONE_MEDIAN_L,
    frame_tone,
    grey_world_gains,
    linear_rgb,
    name_samples,
)
from tests.unit.perception.test_colors import CENTROIDS, PATCH, TRUTH, _encode, _light

ACH = np.array([t in ACHROMATIC for t in TRUTH])
SAMPLES = 48


def _rates(names: list[object]) -> tuple[float, float]:
    ok = np.array([n is t for n, t in zip(names, TRUTH, strict=True)])
    return float(ok.mean()), float(ok[ACH].mean())


def _shaded_bodies(illuminant: str, lit: float, darkest: float, seed: int = 0) -> np.ndarray:
    """K×S×3 sRGB: each centroid's samples lit from ``lit`` down to ``lit · darkest``, evenly."""
    fall = np.linspace(darkest, 1.0, SAMPLES)[None, :, None]
    lin = linear_rgb(CENTROIDS)[:, None, :] * lit * fall * _light(illuminant)
    noise = np.random.default_rng(seed).normal(0.0, 2.0, lin.shape)
    return np.asarray(np.clip(_encode(lin).astype(np.float64) + noise, 0, 255), dtype=np.uint8)


@pytest.mark.parametrize("illuminant", ["d65", "cool"])
@pytest.mark.parametrize("lit", [1.0, 1.2])
def test_a_body_shaded_across_its_width_keeps_its_lightness(illuminant: str, lit: float) -> None:
    bodies = _shaded_bodies(illuminant, lit, darkest=0.4)
    naming = name_samples(bodies, 1.0 / _light(illuminant), lightness_quantile=BODY_LIGHTNESS_QUANTILE)
    top1, achromatic = _rates(list(naming.names))
    assert achromatic >= 0.97, achromatic  # white stays white, silver silver, with its far side in shade
    assert top1 >= 0.8, top1


def _lstar_to_y(lightness: np.ndarray) -> np.ndarray:
    f = (lightness + 16.0) / 116.0
    return np.where(f > 6.0 / 29.0, f**3, 3.0 * (6.0 / 29.0) ** 2 * (f - 4.0 / 29.0))


def _aerial_frame(exposure: float, veil: float, illuminant: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(frame, the chart's patches as K×PATCH²×3): the chart on a tenth of a frame of neutral ground."""
    rng = np.random.default_rng(seed)
    n = len(CENTROIDS)
    side = int(np.ceil(np.sqrt(10 * n)))
    ground = np.clip(rng.normal(TONE_MEDIAN_L, 12.0, side * side), 5.0, 95.0)
    lin = np.repeat(_lstar_to_y(ground)[:, None, None], PATCH * PATCH, axis=1) * np.ones(3)
    where = rng.permutation(side * side)[:n]
    lin[where] = linear_rgb(CENTROIDS)[:, None, :]
    lin = lin * exposure
    lin = (1.0 - veil) * lin + veil * lin.mean(axis=(0, 1))
    lin = lin * _light(illuminant)
    px = np.clip(_encode(lin).astype(np.float64) + rng.normal(0.0, 2.0, lin.shape), 0, 255).astype(np.uint8)
    frame = px.reshape(side, side, PATCH, PATCH, 3).transpose(0, 2, 1, 3, 4).reshape(side * PATCH, side * PATCH, 3)
    return frame, px[where]


def test_a_frame_lit_as_the_reference_is_left_alone() -> None:
    frame, _ = _aerial_frame(1.0, 0.0, "d65")
    tone = frame_tone(frame, grey_world_gains(frame))
    assert abs(tone.median - TONE_MEDIAN_L) < 2.0 and abs(tone.gain - 1.0) < 0.06


@pytest.mark.parametrize("illuminant", ["d65", "cool"])
@pytest.mark.parametrize(("exposure", "veil"), [(0.6, 0.0), (1.4, 0.0), (1.0, 0.2)])
def test_the_frame_tone_undoes_exposure_and_flat_light(illuminant: str, exposure: float, veil: float) -> None:
    frame, patches = _aerial_frame(exposure, veil, illuminant)
    gains = grey_world_gains(frame)
    reference_frame, reference_patches = _aerial_frame(1.0, 0.0, illuminant)
    ref_gains = grey_world_gains(reference_frame)
    reference, _ = _rates(
        list(name_samples(reference_patches, ref_gains, frame_tone(reference_frame, ref_gains)).names)
    )
    top1, achromatic = _rates(list(name_samples(patches, gains, frame_tone(frame, gains)).names))
    raw_top1, raw_achromatic = _rates(list(name_samples(patches, gains).names))
    assert achromatic >= 0.97, achromatic
    assert raw_achromatic <= 0.85  # the case is a real one: without the tone the neutrals are misnamed
    assert top1 >= raw_top1 and top1 >= reference - (0.15 if veil else 0.05), (top1, raw_top1, reference)
