"""Render styles: each is deterministic, classic keeps its bytes, the sun decides where shadows fall.

No test tunes or asserts a threshold on perception; the only ``dusk`` assertions are about its own
definition (a low sun casts longer shadows than a high one), never about how anything performs on it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
import pytest

from services.simulator.synth import camera, light
from services.simulator.synth.combos import Combination
from services.simulator.synth.paint import Painter, paint_scene
from services.simulator.synth.scene import Box, Scene, SceneObject
from services.simulator.synth.styles import CLASSIC, DEFAULT_STYLE, STYLES, SUMMER, RenderStyle, style_named
from shared.errors import ConfigError
from shared.geometry import Bounds
from shared.schemas.vocab import ObjectClass

PPM = 5.0
#: sha256 of ``small_scene()`` painted in ``classic`` at 5 px/m, seed 3, computed with the painter as it
#: was before styles existed (``git show 74af378:services/simulator/synth/paint.py``).
CLASSIC_SMALL_SHA = "fa65572239b2a385e3177101ed02c764ad686525b0eb49ddd6f81a992a6980f9"


def _tree(scene: Scene, x: float, y: float, radius: float, height: float) -> None:
    pts = [
        (x + radius * math.cos(2 * math.pi * i / 14), y + radius * math.sin(2 * math.pi * i / 14)) for i in range(14)
    ]
    obj = SceneObject(
        ObjectClass.TREE_VEGETATION, "Vegetation", pts, height, style={"center": (x, y), "radius": radius}
    )
    scene.add(obj)


def small_scene() -> Scene:
    """Every kind of thing the painter draws but roads: roofs of all shapes, vehicles, trees, a lot, decor."""
    scene = Scene("styles", Bounds(0.0, 0.0, 60.0, 50.0), 10.0)
    roofs = (
        ("gable", "red", "house"),
        ("hip", "brown", "house"),
        ("flat", "white", "shop"),
        ("corrugated", "gray", ""),
    )
    for i, (shape, colour, kind) in enumerate(roofs):
        box = Box(8.0 + 14.0 * i, 38.0, 10.0, 7.0, 0.3 * i)
        attrs: dict[str, str | int | float | bool] = {"roof_shape": shape, "roof_color": colour, "kind": kind}
        scene.add(SceneObject(ObjectClass.BUILDING, "Building", box.corners(), 7.0 + i, attributes=attrs))
    lot = Box.from_extent(4.0, 4.0, 30.0, 20.0)
    scene.add(SceneObject(ObjectClass.PARKING_LOT, "ParkingLot", lot.corners(), 0.0))
    for i, (kind, colour) in enumerate((("Car", "silver"), ("Car", "red"), ("Van", "white"), ("Truck", "blue"))):
        box = Box(8.0 + 6.0 * i, 12.0, 4.4 if kind == "Car" else 6.0, 1.8 if kind == "Car" else 2.2, math.pi / 2)
        cls = ObjectClass.CAR if kind == "Car" else ObjectClass.VAN_TRUCK
        scene.add(SceneObject(cls, kind, box.corners(), 1.5, yaw=box.yaw, attributes={"color": colour}))
    _tree(scene, 40.0, 14.0, 3.5, 9.0)
    _tree(scene, 50.0, 22.0, 2.5, 6.0)
    for kind, extent in (("Driveway", (34.0, 2.0, 38.0, 10.0)), ("Patio", (44.0, 2.0, 50.0, 8.0))):
        scene.add_decor(SceneObject(ObjectClass.GROUND, kind, Box.from_extent(*extent).corners(), 0.0))
    return scene


def one_building(height: float = 10.0) -> Scene:
    """A 10 m square flat roof at the centre of open ground, nothing else."""
    scene = Scene("sun", Bounds(0.0, 0.0, 120.0, 120.0), 10.0)
    attrs: dict[str, str | int | float | bool] = {"roof_shape": "flat", "roof_color": "gray", "kind": "shop"}
    scene.add(
        SceneObject(ObjectClass.BUILDING, "Building", Box(60.0, 60.0, 10.0, 10.0).corners(), height, attributes=attrs)
    )
    return scene


def sha(img: np.ndarray) -> str:
    return hashlib.sha256(img.tobytes()).hexdigest()


def luma(img: np.ndarray) -> np.ndarray:
    return np.asarray(np.asarray(img, np.float64) @ np.array([0.299, 0.587, 0.114]), np.float64)


def mean_around(img: np.ndarray, x: float, y: float, half_m: float = 1.5) -> float:
    """Mean luma of a square of ``2 · half_m`` metres at world (x, y) in a raster of ``one_building``."""
    col, row = x * PPM, (120.0 - y) * PPM
    r = half_m * PPM
    return float(luma(img[round(row - r) : round(row + r), round(col - r) : round(col + r)]).mean())


def test_the_registry_holds_four_styles_and_classic_is_the_default():
    assert {"classic", "summer", "overcast", "dusk"} <= set(STYLES)
    assert DEFAULT_STYLE == "classic"
    assert style_named("classic") is CLASSIC
    with pytest.raises(ConfigError, match="known: "):
        style_named("noir")
    for name in STYLES:
        assert Combination(style=name).validated().style == name


def test_classic_is_the_dataclass_defaults():
    assert RenderStyle("classic", CLASSIC.summary) == CLASSIC


def test_every_suggested_ground_sampling_is_in_range():
    for s in STYLES.values():
        assert s.suggested_mpp is None or 0.1 <= s.suggested_mpp <= 0.2


@pytest.mark.parametrize("name", sorted(STYLES))
def test_every_style_renders_deterministically(name):
    a = paint_scene(small_scene(), PPM, 3, style_named(name))
    b = paint_scene(small_scene(), PPM, 3, style_named(name))
    assert a.dtype == np.uint8 and a.shape == (250, 300, 3)
    assert sha(a) == sha(b)
    if name != "classic":
        assert sha(a) != sha(paint_scene(small_scene(), PPM, 3, CLASSIC))


def test_classic_keeps_the_bytes_of_the_painter_before_styles():
    assert sha(paint_scene(small_scene(), PPM, 3, CLASSIC)) == CLASSIC_SMALL_SHA


def test_classic_sun_is_the_old_draw():
    rng = np.random.default_rng([9, 0xC0FFEE])
    a = math.radians(70.0 + float(rng.uniform(-15.0, 15.0)))
    k = float(rng.uniform(0.45, 0.7))
    sun = light.sun_for(CLASSIC, np.random.default_rng([9, 0xC0FFEE]))
    assert sun.shadow_dir == (math.cos(a), math.sin(a)) and sun.shadow_k == k and sun.elevation is None


@pytest.mark.parametrize(("azimuth", "away"), [(0.0, (0, -1)), (90.0, (-1, 0)), (180.0, (0, 1)), (270.0, (1, 0))])
def test_shadows_lie_opposite_the_sun(azimuth, away):
    style = dataclasses.replace(SUMMER, name="test", sun_azimuth_deg=azimuth, sun_jitter_deg=0.0)
    img = paint_scene(one_building(), PPM, 4, style)
    d = 7.0  # metres from the centre: 2 m past the wall, inside a 5 m shadow
    shadow_side = mean_around(img, 60.0 + away[0] * d, 60.0 + away[1] * d)
    sun_side = mean_around(img, 60.0 - away[0] * d, 60.0 - away[1] * d)
    across = mean_around(img, 60.0 + away[1] * d, 60.0 + away[0] * d)
    assert shadow_side < 0.75 * sun_side
    assert shadow_side < 0.75 * across


def test_a_shadow_is_height_over_tan_elevation():
    for elevation in (15.0, 45.0, 63.0):
        style = dataclasses.replace(SUMMER, name="test", sun_elevation_deg=elevation, sun_jitter_deg=0.0)
        sun = light.sun_for(style, np.random.default_rng(0))
        assert sun.shadow_k == pytest.approx(1.0 / math.tan(math.radians(elevation)))


def _shadow_reach(img: np.ndarray, shadow_dir: tuple[float, float]) -> float:
    """How far (m, from the building centre) the ground stays darker than the open ground behind the sun."""
    lit = mean_around(img, 60.0 - shadow_dir[0] * 20.0, 60.0 - shadow_dir[1] * 20.0, 3.0)
    reach = 0.0
    for step in np.arange(6.0, 58.0, 0.5):
        x, y = 60.0 + shadow_dir[0] * step, 60.0 + shadow_dir[1] * step
        if mean_around(img, x, y, 0.6) < 0.8 * lit:
            reach = float(step)
    return reach


def test_dusk_shadows_are_longer_than_summer_shadows():
    reach = {}
    for name in ("summer", "dusk"):
        p = Painter(one_building(), PPM, 4, style_named(name))
        reach[name] = _shadow_reach(p.paint(), p.shadow_dir)
    assert reach["summer"] > 6.0  # there is a shadow past the wall at all
    assert reach["dusk"] > 2.0 * reach["summer"]


def test_roof_facets_facing_the_sun_are_lit():
    sun = light.sun_for(SUMMER, np.random.default_rng(1))
    to_sun = sun.to_sun
    toward = light.facet_gain(sun, SUMMER, to_sun)
    away = light.facet_gain(sun, SUMMER, (-to_sun[0], -to_sun[1]))
    across = light.facet_gain(sun, SUMMER, (-to_sun[1], to_sun[0]))
    assert away < across < toward
    assert across == pytest.approx(1.0)
    classic = light.sun_for(CLASSIC, np.random.default_rng(1))
    assert light.facet_gain(classic, CLASSIC, (1.0, 0.0)) == 1.0 + 0.28 * classic.to_sun[0]


def _develop(style: RenderStyle, seed: int = 1) -> np.ndarray:
    flat = np.full((96, 96, 3), 120.0, np.float32)
    return camera.develop(flat, style, np.ones(3, np.float32), np.random.default_rng(seed), PPM)


@pytest.mark.parametrize("name", sorted(STYLES))
def test_jpeg_is_applied_exactly_when_the_style_says(name):
    style = style_named(name)
    out = _develop(style)
    raw = _develop(dataclasses.replace(style, jpeg_quality=None))
    if style.jpeg_quality is None:
        assert np.array_equal(out, raw)
    else:
        assert not np.array_equal(out, raw)
        assert np.array_equal(out, camera.jpeg(raw, style.jpeg_quality))


def _pixel_noise(img: np.ndarray) -> float:
    return float(np.diff(np.asarray(img, np.float64), axis=1).std() / math.sqrt(2.0))


def test_sensor_noise_follows_the_style():
    noise = {name: _pixel_noise(_develop(dataclasses.replace(s, jpeg_quality=None))) for name, s in STYLES.items()}
    assert all(n > 1.0 for n in noise.values())
    assert noise["overcast"] > noise["classic"] > noise["summer"]


def test_white_balance_casts_the_colour():
    warm = _develop(dataclasses.replace(CLASSIC, white_balance=(1.1, 1.0, 0.85))).reshape(-1, 3).mean(axis=0)
    assert warm[0] > warm[1] > warm[2]


@pytest.mark.parametrize("name", sorted(STYLES))
def test_a_style_changes_pixels_never_the_ground_truth(name):
    scene = small_scene()
    before = scene.ground_truth()
    paint_scene(scene, PPM, 3, style_named(name))
    assert scene.ground_truth() == before
