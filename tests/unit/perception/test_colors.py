"""Colour naming against a published colour set, under other lights and shades (no renderer palette).

The colours are the ISCC–NBS centroids (and, as a check that does not reuse the prototypes, the
CSS Color Module basic keywords), each with the vocabulary name the naming maps it to. They are
rendered as a chart of patches on a medium-gray ground and lit by a von Kries channel scaling:
D65 (none), an A-like warm light and an overcast-like cool light, each patch dimmed or brightened
0.5–1.2× in luminance, with sensor noise.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from services.perception.colors import (
    ACHROMATIC,
    grey_world_gains,
    lab_from_linear,
    linear_rgb,
    name_pixels,
    name_samples,
    rgb_to_lab,
)
from services.perception.iscc_nbs import srgb_table, vocabulary_name
from shared.schemas.detection import Detection
from shared.schemas.vocab import Color

NAMES, CENTROIDS = srgb_table()
TRUTH = [vocabulary_name(n, float(v)) for n, v in zip(NAMES, rgb_to_lab(CENTROIDS)[:, 0], strict=True)]
# CIE XYZ of the illuminants (Y = 1): D65, A (tungsten, 2856 K), D75 (overcast north sky).
ILLUMINANTS = {"d65": (0.95047, 1.0, 1.08883), "warm": (1.09850, 1.0, 0.35585), "cool": (0.94972, 1.0, 1.22638)}
SHADES = (0.5, 0.7, 1.0, 1.2)
_M = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
PATCH = 8  # pixels a side
# CSS Color Module Level 4 keywords whose vocabulary name is not in doubt.
CSS = {
    Color.WHITE: (0xFF, 0xFF, 0xFF),
    Color.SILVER: (0xC0, 0xC0, 0xC0),
    Color.GRAY: (0x80, 0x80, 0x80),
    Color.BLACK: (0x00, 0x00, 0x00),
    Color.RED: (0xFF, 0x00, 0x00),
    Color.DARK_RED: (0x8B, 0x00, 0x00),
    Color.BLUE: (0x00, 0x00, 0xFF),
    Color.DARK_BLUE: (0x00, 0x00, 0x8B),
    Color.LIGHT_BLUE: (0xAD, 0xD8, 0xE6),
    Color.GREEN: (0x00, 0x80, 0x00),
    Color.YELLOW: (0xFF, 0xFF, 0x00),
    Color.ORANGE: (0xFF, 0xA5, 0x00),
    Color.BROWN: (0x8B, 0x45, 0x13),  # saddlebrown
    Color.PINK: (0xFF, 0xC0, 0xCB),
    Color.PURPLE: (0x80, 0x00, 0x80),
}


def _encode(lin: np.ndarray) -> np.ndarray:
    lin = np.clip(lin, 0.0, 1.0)
    v = np.where(lin <= 0.0031308, lin * 12.92, 1.055 * lin ** (1 / 2.4) - 0.055)
    return np.clip(np.round(v * 255), 0, 255).astype(np.uint8)


def _light(illuminant: str) -> np.ndarray:
    """Von Kries channel gains of ``illuminant`` relative to D65, at equal luminance."""
    g = np.linalg.solve(_M, np.array(ILLUMINANTS[illuminant])) / np.linalg.solve(_M, np.array(ILLUMINANTS["d65"]))
    return np.asarray(g / (g @ _M[1]), dtype=np.float64)


def _chart(colours: np.ndarray, illuminant: str, shade: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A frame: one PATCH² patch per colour on a medium-gray ground of equal area; and the patches' pixels."""
    n = len(colours)
    side = int(np.ceil(np.sqrt(2 * n)))
    lin = np.full((side * side, PATCH * PATCH, 3), linear_rgb(np.array([0x84, 0x84, 0x82], np.uint8)))
    lin[:n] = linear_rgb(colours)[:, None, :] * shade
    lin = lin * _light(illuminant)
    noise = np.random.default_rng(seed).normal(0.0, 2.0, lin.shape)
    pixels = np.clip(_encode(lin).astype(np.float64) + noise, 0, 255).astype(np.uint8)
    frame = pixels.reshape(side, side, PATCH, PATCH, 3).transpose(0, 2, 1, 3, 4).reshape(side * PATCH, side * PATCH, 3)
    return frame, pixels[:n]


def _name_chart(colours: np.ndarray, illuminant: str, shade: float, *, normalise: bool = True):
    frame, patches = _chart(colours, illuminant, shade)
    return name_samples(patches, grey_world_gains(frame) if normalise else None)


def _rates(naming, truth: list[Color]) -> tuple[float, float]:
    top1 = np.mean([n is t for n, t in zip(naming.names, truth, strict=True)])
    top3 = np.mean([t in [c for c, _ in top] for top, t in zip(naming.top, truth, strict=True)])
    return float(top1), float(top3)


def test_lab_is_cie_lab():
    # sRGB primaries and white in CIE L*a*b* (D65), as published for sRGB.
    lab = lab_from_linear(linear_rgb(np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]], np.uint8)))
    assert np.allclose(lab[0], [53.24, 80.09, 67.20], atol=0.1)
    assert np.allclose(lab[1], [87.73, -86.18, 83.18], atol=0.1)
    assert np.allclose(lab[2], [32.30, 79.19, -107.86], atol=0.1)
    assert np.allclose(lab[3], [100.0, 0.0, 0.0], atol=0.05)


def test_every_vocabulary_colour_has_centroids():
    assert set(TRUTH) == set(Color)


def test_centroids_in_daylight_get_their_names():
    top1, top3 = _rates(_name_chart(CENTROIDS, "d65", 1.0, normalise=False), TRUTH)
    # the misses are mostly the grayish centroids (chroma under CHROMA_HIGH), named as neutrals
    assert top1 >= 0.82 and top3 >= 0.95


#: least top-1 accuracy per shade: dark red / red, dark blue / blue, gray / silver / white are told
#: apart by lightness, which shade changes; hue and chroma are relit and survive it
MIN_TOP1 = {0.5: 0.48, 0.7: 0.64, 1.0: 0.8, 1.2: 0.74}


@pytest.mark.parametrize("illuminant", list(ILLUMINANTS))
@pytest.mark.parametrize("shade", SHADES)
def test_centroids_under_other_lights_and_shades(illuminant, shade):
    naming = _name_chart(CENTROIDS, illuminant, shade)
    top1, top3 = _rates(naming, TRUTH)
    warm_loss = 0.12 if illuminant == "warm" and shade >= 1.0 else 0.0  # the red channel clips under tungsten
    assert top1 >= MIN_TOP1[shade] - warm_loss, top1
    assert top3 >= 0.88 - warm_loss, top3
    neutral = [n in ACHROMATIC for n, t in zip(naming.names, TRUTH, strict=True) if t in ACHROMATIC]
    assert np.mean(neutral) >= (0.8 if warm_loss else 0.97)


@pytest.mark.parametrize("illuminant", ["warm", "cool"])
def test_grey_world_removes_the_cast(illuminant):
    frame, _ = _chart(CENTROIDS, illuminant, 1.0)
    gains = grey_world_gains(frame)
    inverse = 1.0 / _light(illuminant)
    ratio = gains / inverse
    assert np.allclose(ratio / ratio[1], 1.0, atol=0.05)
    without, _ = _rates(_name_chart(CENTROIDS, illuminant, 1.0, normalise=False), TRUTH)
    with_, _ = _rates(_name_chart(CENTROIDS, illuminant, 1.0), TRUTH)
    assert with_ >= without + (0.3 if illuminant == "warm" else 0.01)


def test_grey_world_leaves_a_neutral_frame_alone():
    frame, _ = _chart(CENTROIDS, "d65", 1.0)
    assert np.allclose(grey_world_gains(frame), 1.0, atol=0.05)  # the medium gray ground is a little warm


#: CSS keywords at the gamut's corners that the ISCC–NBS surface colours name otherwise: darkred and
#: darkblue are a vivid red and blue darkened (lightness is half-weighted), orange is ISCC–NBS's
#: vivid orange yellow; lightblue's chroma (C*ab ≈ 15) sits at the chromatic threshold. They must
#: still be among the three likeliest names.
CSS_ELSEWHERE = {Color.DARK_RED, Color.DARK_BLUE, Color.ORANGE, Color.LIGHT_BLUE}


@pytest.mark.parametrize("illuminant", ["d65", "cool"])  # the CSS primaries clip under tungsten
def test_css_basic_colours(illuminant):
    colours = np.array(list(CSS.values()), np.uint8)
    naming = _name_chart(colours, illuminant, 1.0)
    for colour, name, top in zip(CSS, naming.names, naming.top, strict=True):
        assert colour in [c for c, _ in top], (colour, top)
        if colour not in CSS_ELSEWHERE:
            assert name is colour, (colour, name)


def _patch(rgb, n=200, noise=4.0, seed=0):
    rng = np.random.default_rng(seed)
    return np.clip(np.array(rgb, dtype=np.float64) + rng.normal(0, noise, (n, 3)), 0, 255).astype(np.uint8)


def _centroid(name: str) -> tuple[int, int, int]:
    r, g, b = CENTROIDS[NAMES.index(name)]
    return int(r), int(g), int(b)


def test_a_shaded_roof_facet_keeps_a_red_roof_red():
    red = np.array(_centroid("dark reddish orange"), np.float64)  # terracotta
    lit = _encode(linear_rgb(_patch(red, 120)) * 1.2)
    shaded = _encode(linear_rgb(_patch(red, 120, seed=1)) * 0.35)
    naming = name_pixels(np.concatenate([lit, shaded]))
    assert naming is not None and naming.names[0] is Color.RED and bool(naming.chromatic[0])


def test_windscreens_do_not_darken_a_car():
    glass = _patch((34, 38, 46), 60, seed=2)
    for name, colour in (("white", Color.WHITE), ("vivid red", Color.RED), ("strong blue", Color.BLUE)):
        naming = name_pixels(np.concatenate([_patch(_centroid(name), 140), glass]))
        assert naming is not None and naming.names[0] is colour, name


def test_specular_glints_do_not_whiten_a_car():
    glint = _patch((250, 250, 250), 30, seed=3)
    naming = name_pixels(np.concatenate([_patch(_centroid("strong red"), 170), glint]))
    assert naming is not None and naming.names[0] is Color.RED


def test_a_dull_gray_is_not_given_a_hue():
    naming = name_pixels(_patch((118, 112, 122), 200))  # a faint purple cast on medium gray
    assert naming is not None and naming.names[0] is Color.GRAY and not bool(naming.chromatic[0])


def test_the_distribution_is_a_top_three_of_probabilities():
    naming = _name_chart(CENTROIDS, "d65", 1.0)
    for name, conf, top in zip(naming.names, naming.confidence, naming.top, strict=True):
        ps = [p for _, p in top]
        assert len(top) == 3 and len({c for c, _ in top}) == 3
        assert top[0][0] is name and ps[0] == conf
        assert ps == sorted(ps, reverse=True) and all(0.0 <= p <= 1.0 for p in ps) and sum(ps) <= 1.0 + 1e-3


def test_no_pixels_no_name():
    assert name_pixels(np.zeros((0, 3), dtype=np.uint8)) is None


def _detection(**kw):
    return Detection(
        label="car", score=0.9, box_px=[0, 0, 4, 4], world_polygon=[(0, 0), (4, 0), (4, 2)], centroid=(2, 1), **kw
    )


def test_the_detection_carries_the_distribution_and_validates_it():
    d = _detection(color=Color.RED, color_distribution={Color.RED: 0.7, Color.DARK_RED: 0.2})
    again = Detection.from_bytes(d.to_bytes())
    assert again == d and list(again.color_distribution) == [Color.RED, Color.DARK_RED]
    assert _detection().color_distribution == {}  # older messages still parse
    with pytest.raises(ValidationError):
        _detection(color_distribution={"red": 0.7, "blue": 0.4})  # sums to more than 1
    with pytest.raises(ValidationError):
        _detection(color_distribution={"mauve": 0.5})  # not in the vocabulary
    with pytest.raises(ValidationError):
        _detection(color_distribution={"red": 1.5})
    with pytest.raises(ValidationError):
        _detection(color_distribution={"red": -0.1})
