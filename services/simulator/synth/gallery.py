"""One picture of every layout family × render style: the same spot seen from 50 m and 100 m.

For people deciding whether the worlds look like aerial imagery, and for reviewers of a new style
or family. A family's layout does not depend on the style (the painter has its own random stream),
so a row of the sheet shows one place under every look.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from services.simulator.synth.combos import Combination
from services.simulator.synth.family import family_named
from services.simulator.synth.generate import _tree_cover
from services.simulator.synth.names import NamePool
from services.simulator.synth.paint import paint_scene
from services.simulator.synth.scene import Scene
from services.simulator.synth.sizes import default_sizes_path, load_sizes
from services.simulator.synth.styles import style_named
from shared.geometry import Bounds, Point2D, Pose4D, crop_affine
from shared.schemas.vocab import ObjectClass

LABEL_PX = 26


def _scene(seed: int, family: str, size_m: float) -> Scene:
    rng = np.random.default_rng([seed, 0, 1])
    scene = Scene(f"gallery_{family}", Bounds(0.0, 0.0, size_m, size_m), 10.0)
    names = NamePool(np.random.default_rng([seed, 999]))
    family_named(family)(rng, scene, names, load_sizes(default_sizes_path())).build()
    _tree_cover(scene)
    return scene


def _spot(scene: Scene) -> Point2D:
    """The named place nearest the block centre that is not a road (a shop, a car park), else the centre."""
    b = scene.bounds
    cx, cy = (b.x_min + b.x_max) / 2.0, (b.y_min + b.y_max) / 2.0
    places = [o for o in scene.named() if o.object_class is not ObjectClass.ROAD]
    if not places:
        return Point2D(cx, cy)
    best = min(places, key=lambda o: (o.position[0] - cx) ** 2 + (o.position[1] - cy) ** 2)
    return Point2D(*best.position)


def _view(raster: NDArray[np.uint8], scene: Scene, ppm: float, spot: Point2D, alt: float, n: int) -> NDArray[np.uint8]:
    pose = Pose4D(spot.x, spot.y, scene.ground_level + alt, np.pi / 2.0)
    m = crop_affine(pose, scene.ground_level, n, scene.bounds, ppm)
    out = cv2.warpAffine(raster, m, (n, n), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return np.asarray(out, dtype=np.uint8)


def _label(tile: NDArray[np.uint8], text: str) -> NDArray[np.uint8]:
    bar = np.full((LABEL_PX, tile.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, text, (6, LABEL_PX - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    return np.vstack([bar, tile])


def gallery_sheet(
    seed: int,
    families: Sequence[str],
    styles: Sequence[str],
    altitudes: Sequence[float] = (50.0, 100.0),
    tile_px: int = 320,
    size_m: float = 360.0,
    mpp: float = 0.2,
) -> NDArray[np.uint8]:
    """An RGB sheet: a row per family, a column per style × altitude, each tile labelled."""
    for f in families:
        for s in styles:
            Combination(f, s).validated()
    ppm = 1.0 / mpp
    rows = []
    for family in families:
        scene = _scene(seed, family, size_m)
        spot = _spot(scene)
        tiles = []
        for style in styles:
            raster = paint_scene(scene, ppm, seed * 1000, style_named(style))
            for alt in altitudes:
                held = " (held-out)" if Combination(family, style).held_out else ""
                tiles.append(
                    _label(_view(raster, scene, ppm, spot, alt, tile_px), f"{family} / {style}{held} / {alt:g} m")
                )
        rows.append(np.hstack([np.pad(t, ((2, 2), (2, 2), (0, 0)), constant_values=255) for t in tiles]))
    return np.vstack(rows)
