"""Where a stage policy looks: the landmark, the part of it the relation points to, the search area.

* The **landmark region** is the landmark's polygon (the paper's Navigate ends within 50 m of it).
* The **focus** narrows it: for a road with another landmark mentioned, the stretch of the road
  nearest that landmark ("on Walsall Road across from McDonald's"); for a compass relation ("north
  of the One Stop"), the half on that side of its centroid.
* The **search area** is the focus grown by the search radius, clipped to the map.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import shapely
from shapely.geometry import Point as ShPoint
from shapely.geometry import Polygon as ShPolygon
from shapely.geometry import box
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

from services.reasoner.parsing import ParseDetail
from services.reasoner.parsing.landmarks import LandmarkGrounder, is_road_name
from shared.geometry import COMPASS_VECTORS, Bounds
from shared.schemas.priors import Landmark
from shared.schemas.vocab import LandmarkCategory


def polygon(lm: Landmark) -> BaseGeometry:
    """The landmark's polygon, repaired if it self-intersects."""
    poly = ShPolygon([(p.x, p.y) for p in lm.polygon])
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
    if poly.is_empty or poly.area <= 0.0:
        poly = ShPoint(lm.center.x, lm.center.y).buffer(1.0)
    return poly


def is_road(lm: Landmark) -> bool:
    if lm.category is LandmarkCategory.ROAD:
        return True
    return lm.category is LandmarkCategory.OTHER and is_road_name(lm.name)


def find_landmark(name: str | None, landmarks: Sequence[Landmark]) -> Landmark | None:
    """The landmark a (possibly misspelt) name refers to among ``landmarks``."""
    if not name or not landmarks:
        return None
    by_name = {lm.name: lm for lm in landmarks}
    if name in by_name:
        return by_name[name]
    resolved = LandmarkGrounder(list(by_name)).resolve(name)
    return by_name.get(resolved) if resolved else None


@dataclass(frozen=True)
class Focus:
    landmark: Landmark
    region: BaseGeometry  # the landmark polygon
    focus: BaseGeometry  # the part the relation points to
    side: str | None
    anchor: str | None  # the landmark that picked a road's stretch
    note: str


def _half_plane(center: tuple[float, float], side: str, extent: float, margin: float) -> BaseGeometry:
    """The half of the plane on ``side`` of ``center`` (shifted back by ``margin``)."""
    ux, uy = COMPASS_VECTORS[side]
    cx, cy = center[0] - ux * margin, center[1] - uy * margin
    px, py = -uy, ux  # along the dividing line
    e = extent
    return ShPolygon(
        [
            (cx + px * e, cy + py * e),
            (cx + px * e + ux * e, cy + py * e + uy * e),
            (cx - px * e + ux * e, cy - py * e + uy * e),
            (cx - px * e, cy - py * e),
        ]
    )


def focus_of(
    landmark: Landmark,
    detail: ParseDetail | None,
    landmarks: Sequence[Landmark],
    *,
    stretch_radius_m: float,
    side_margin_m: float,
) -> Focus:
    region = polygon(landmark)
    focus = region
    side = detail.primary_side if detail is not None and detail.parsed.primary_landmark == landmark.name else None
    anchor: str | None = None
    notes: list[str] = []
    if detail is not None and is_road(landmark):
        for name in [n for n in detail.parsed.landmarks if n != landmark.name]:
            other = find_landmark(name, landmarks)
            if other is None or other.name == landmark.name:
                continue
            stretch = region.intersection(polygon(other).buffer(stretch_radius_m))
            if not stretch.is_empty and stretch.area > 1.0:
                focus, anchor = stretch, other.name
                notes.append(f"the stretch of {landmark.name} nearest {other.name}")
                break
    if side is not None:
        c = focus.centroid
        extent = 4.0 * math.sqrt(max(focus.envelope.area, 1.0)) + 200.0
        half = focus.intersection(_half_plane((c.x, c.y), side, extent, side_margin_m))
        if not half.is_empty and half.area > 1.0:
            focus = half
            notes.append(f"the {side} side of {landmark.name}")
    return Focus(landmark, region, focus, side, anchor, "; ".join(notes) or landmark.name)


def search_area(f: Focus, bounds: Bounds, radius_m: float) -> BaseGeometry:
    """The focus grown by ``radius_m`` on the relation's side, clipped to the map."""
    area = f.focus.buffer(radius_m)
    if f.side is not None:
        c = f.focus.centroid
        extent = 4.0 * math.sqrt(max(area.envelope.area, 1.0)) + 200.0
        area = area.intersection(_half_plane((c.x, c.y), f.side, extent, radius_m * 0.25))
    clipped = area.intersection(box(bounds.x_min, bounds.y_min, bounds.x_max, bounds.y_max))
    return clipped if not clipped.is_empty else area


def nearest_point(geom: BaseGeometry, x: float, y: float) -> tuple[float, float]:
    p = ShPoint(x, y)
    if geom.contains(p):
        return x, y
    _, q = nearest_points(p, geom)
    return q.x, q.y


def distance_to(geom: BaseGeometry, x: float, y: float) -> float:
    return float(geom.distance(ShPoint(x, y)))
