"""Colours and fonts of the SCM rendering (RGB)."""

from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path

from PIL import ImageFont

from shared.schemas.vocab import LandmarkCategory, ObjectClass

RGB = tuple[int, int, int]

BACKGROUND: RGB = (246, 244, 238)
OUTSIDE: RGB = (205, 205, 205)
EXPLORED: RGB = (150, 110, 220)
EXPLORED_ALPHA = 0.30
VIEW_FIELD: RGB = (245, 130, 20)
TRAJECTORY: RGB = (40, 40, 40)
UAV_FILL: RGB = (230, 20, 20)
UAV_EDGE: RGB = (255, 220, 0)
TEXT: RGB = (20, 20, 20)
LABEL_BOX: RGB = (255, 255, 255)
LABEL_EDGE: RGB = (120, 120, 120)

CLASS_COLOURS: dict[ObjectClass, RGB] = {
    ObjectClass.CAR: (215, 48, 39),
    ObjectClass.VAN_TRUCK: (244, 109, 67),
    ObjectClass.BUILDING: (140, 81, 10),
    ObjectClass.PARKING_LOT: (69, 117, 180),
    ObjectClass.ROAD: (90, 90, 90),
    ObjectClass.GROUND: (102, 189, 99),
    ObjectClass.TREE_VEGETATION: (26, 120, 60),
    ObjectClass.OTHER: (152, 78, 163),
}

#: (fill, outline) per landmark category.
LANDMARK_COLOURS: dict[LandmarkCategory, tuple[RGB, RGB]] = {
    LandmarkCategory.GREEN_SPACE: ((214, 236, 206), (120, 170, 110)),
    LandmarkCategory.PARKING_LOT: ((221, 230, 240), (120, 145, 180)),
    LandmarkCategory.ROAD: ((224, 224, 224), (150, 150, 150)),
    LandmarkCategory.BUILDING: ((236, 222, 196), (160, 135, 100)),
    LandmarkCategory.POI: ((250, 240, 200), (180, 160, 90)),
    LandmarkCategory.OTHER: ((235, 235, 235), (160, 160, 160)),
}
#: Landmarks drawn first sit underneath: big flat areas, then roads, then buildings and POIs.
LANDMARK_ORDER = (
    LandmarkCategory.GREEN_SPACE,
    LandmarkCategory.PARKING_LOT,
    LandmarkCategory.OTHER,
    LandmarkCategory.ROAD,
    LandmarkCategory.BUILDING,
    LandmarkCategory.POI,
)


def _font_path() -> Path | None:
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(next(iter(spec.submodule_search_locations))) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
    return path if path.is_file() else None


@lru_cache(maxsize=32)
def font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans (full Unicode) when matplotlib's copy is there, else Pillow's built-in font."""
    path = _font_path()
    if path is not None:
        return ImageFont.truetype(str(path), size)
    return ImageFont.load_default(size)
