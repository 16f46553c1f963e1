"""HSG nodes: one block, the landmarks of the priors, and the objects merged from detections.

All three share :class:`Node` (what the query executor reads: id, layer, class, position, outline,
confidence); :class:`ObjectNode` also carries the sighting history the merge needs. Geometry is
held as a NumPy outline plus a cached shapely polygon for the spatial predicates.
"""

from __future__ import annotations

import math
from dataclasses import InitVar, dataclass, field
from typing import Any

import cv2
import numpy as np
import shapely
from numpy.typing import NDArray

from shared.geometry import polygon_centroid
from shared.schemas.memory import Layer
from shared.schemas.priors import Landmark
from shared.schemas.vocab import Color, LandmarkCategory, ObjectClass

Outline = NDArray[np.float64]  # K×2 world metres

LAYER_RANK: dict[Layer, int] = {Layer.BLOCK: 0, Layer.LANDMARK: 1, Layer.OBJECT: 2}

#: Classes whose detections are whole objects (the best sighting's outline is kept); the others
#: are seen in parts (roads, lots, lawns, big buildings) and their sightings are united.
COMPACT_CLASSES = frozenset({ObjectClass.CAR, ObjectClass.VAN_TRUCK, ObjectClass.OTHER})
VEHICLE_CLASSES = frozenset({ObjectClass.CAR, ObjectClass.VAN_TRUCK})

CATEGORY_CLASS: dict[LandmarkCategory, ObjectClass] = {
    LandmarkCategory.ROAD: ObjectClass.ROAD,
    LandmarkCategory.BUILDING: ObjectClass.BUILDING,
    LandmarkCategory.PARKING_LOT: ObjectClass.PARKING_LOT,
    LandmarkCategory.GREEN_SPACE: ObjectClass.GROUND,
    LandmarkCategory.POI: ObjectClass.OTHER,
    LandmarkCategory.OTHER: ObjectClass.OTHER,
}


def as_outline(points: Any) -> Outline:
    return np.asarray(points, dtype=np.float64).reshape(-1, 2)


def make_polygon(outline: Outline) -> shapely.Polygon:
    """A valid shapely polygon of an outline (self-intersecting masks are repaired, not rejected)."""
    poly = shapely.Polygon(outline)
    if poly.is_valid:
        return poly
    fixed = shapely.make_valid(poly)
    parts = [g for g in getattr(fixed, "geoms", [fixed]) if isinstance(g, shapely.Polygon) and g.area > 0]
    if not parts:
        return shapely.convex_hull(shapely.MultiPoint(outline))
    return max(parts, key=lambda g: g.area)


def rect_dims(outline: Outline) -> tuple[float, float, float]:
    """(length, width, heading of the long side as an undirected axis in [−π/2, π/2))."""
    c = outline.mean(axis=0)
    (_, _), (w, h), angle = cv2.minAreaRect((outline - c).astype(np.float32))
    theta = math.radians(angle)
    if w < h:
        w, h = h, w
        theta += math.pi / 2
    return float(w), float(h), axis_angle(theta)


def axis_angle(theta: float) -> float:
    """An undirected axis angle folded into [−π/2, π/2)."""
    return (theta + math.pi / 2) % math.pi - math.pi / 2


@dataclass(eq=False)
class Node:
    """What every layer has."""

    id: str
    seq: int
    layer: Layer
    object_class: ObjectClass
    outline: Outline
    centroid: tuple[float, float]
    geom: shapely.Polygon = field(init=False, repr=False)
    area: float = field(init=False)
    radius: float = field(init=False)  # farthest outline vertex from the centroid

    def __post_init__(self) -> None:
        self.refresh_geometry()

    def refresh_geometry(self, geom: shapely.Polygon | None = None) -> None:
        """Derive the polygon, area and radius from the outline (``geom``: an already-built polygon)."""
        self.geom = geom if geom is not None else make_polygon(self.outline)
        self.area = float(self.geom.area)
        d = self.outline - np.asarray(self.centroid)
        self.radius = float(np.sqrt((d * d).sum(axis=1)).max()) if len(d) else 0.0

    @property
    def bbox(self) -> list[float]:
        x0, y0 = self.outline.min(axis=0)
        x1, y1 = self.outline.max(axis=0)
        return [float(x0), float(y0), float(x1), float(y1)]

    @property
    def order_key(self) -> tuple[int, int]:
        return LAYER_RANK[self.layer], self.seq

    @property
    def name(self) -> str | None:
        return None

    @property
    def color(self) -> Color | None:
        return None

    @property
    def confidence(self) -> float:
        return 1.0

    @property
    def sightings(self) -> int:
        return 0

    @property
    def first_seen(self) -> int:
        return -1

    @property
    def last_seen(self) -> int:
        return -1

    def attributes(self) -> dict[str, str]:
        return {}


@dataclass(eq=False)
class BlockNode(Node):
    map_name: str = ""

    @property
    def name(self) -> str | None:
        return self.map_name


@dataclass(eq=False)
class LandmarkNode(Node):
    landmark_name: str = ""
    category: LandmarkCategory = LandmarkCategory.OTHER
    raw_type: str = ""
    corners: Outline = field(default_factory=lambda: np.zeros((0, 2)))

    @classmethod
    def of(cls, lm: Landmark, index: int, min_turn_deg: float) -> LandmarkNode:
        outline = as_outline(lm.polygon)
        return cls(
            id=f"lm_{index:04d}",
            seq=index,
            layer=Layer.LANDMARK,
            object_class=CATEGORY_CLASS[lm.category],
            outline=outline,
            centroid=(float(lm.center.x), float(lm.center.y)),
            landmark_name=lm.name,
            category=lm.category,
            raw_type=lm.object_type,
            corners=corner_vertices(outline, min_turn_deg),
        )

    @property
    def name(self) -> str | None:
        return self.landmark_name

    def attributes(self) -> dict[str, str]:
        out = {"category": self.category.value, "object_class": self.object_class.value}
        if self.raw_type:
            out["raw_type"] = self.raw_type
        return out


def corner_vertices(outline: Outline, min_turn_deg: float) -> Outline:
    """Vertices where the outline turns by at least ``min_turn_deg`` (a polygon's real corners)."""
    pts = outline
    if len(pts) > 1 and np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(pts) < 3:
        return pts.copy()
    prev = pts - np.roll(pts, 1, axis=0)
    nxt = np.roll(pts, -1, axis=0) - pts
    a1 = np.arctan2(prev[:, 1], prev[:, 0])
    a2 = np.arctan2(nxt[:, 1], nxt[:, 0])
    turn = np.abs((a2 - a1 + math.pi) % (2 * math.pi) - math.pi)
    keep = turn >= math.radians(min_turn_deg)
    return pts[keep].copy()


@dataclass(eq=False)
class ObjectNode(Node):
    """An object merged from one or more sightings."""

    # The estimate (updated by every sighting) and what the node publishes (centroid, outline, size,
    # heading: what rules, views and queries read), refreshed from the estimate when it moved or
    # changed shape enough to matter — so a re-sighting that changes nothing costs no edge update.
    weight: float = 0.0  # sum of detection scores (the estimate is their weighted mean)
    estimate: tuple[float, float] = (0.0, 0.0)
    best_outline: Outline = field(default_factory=lambda: np.zeros((0, 2)))
    best_centroid: tuple[float, float] = (0.0, 0.0)
    best_score: float = 0.0
    est_dims: tuple[float, float, float] = (0.0, 0.0, 0.0)  # length, width, heading of the estimate
    length: float = 0.0
    width: float = 0.0
    heading: float = 0.0
    color_votes: dict[str, float] = field(default_factory=dict)
    #: summed colour distributions of the sightings (empty until one carried a distribution)
    color_mass: dict[str, float] = field(default_factory=dict)
    emb_sum: NDArray[np.float64] | None = None
    conf: float = 0.0
    first: int = -1
    last: int = -1
    count: int = 0
    phrase: str = ""
    extras: dict[str, str] = field(default_factory=dict)  # row_id, row_index, … (derived)
    prebuilt: InitVar[shapely.Polygon | None] = None  # the outline's polygon, when the caller has it

    def __post_init__(self, prebuilt: shapely.Polygon | None) -> None:
        self.refresh_geometry(prebuilt)

    voted: Color | None = None  # the majority colour of color_votes (set by set_votes)

    def set_votes(self, votes: dict[str, float]) -> None:
        self.color_votes = votes
        self.voted = Color(max(sorted(votes), key=lambda k: votes[k])) if votes else None

    @property
    def color(self) -> Color | None:
        return self.voted

    @property
    def confidence(self) -> float:
        return self.conf

    @property
    def sightings(self) -> int:
        return self.count

    @property
    def first_seen(self) -> int:
        return self.first

    @property
    def last_seen(self) -> int:
        return self.last

    @property
    def compact(self) -> bool:
        return self.object_class in COMPACT_CLASSES

    def embedding(self) -> NDArray[np.float64] | None:
        if self.emb_sum is None:
            return None
        n = float(np.linalg.norm(self.emb_sum))
        return self.emb_sum / n if n > 0 else None

    def attributes(self) -> dict[str, str]:
        out = dict(self.extras)
        if self.phrase:
            out["phrase"] = self.phrase
        out["length_m"] = f"{self.length:.2f}"
        out["width_m"] = f"{self.width:.2f}"
        out["heading_deg"] = f"{math.degrees(self.heading):.1f}"
        out["shape"] = shape_word(self.length, self.width)
        return out


def shape_word(length: float, width: float) -> str:
    if width <= 0:
        return "unknown"
    aspect = length / width
    if aspect >= 2.5:
        return "long"
    if aspect <= 1.3:
        return "square"
    return "rectangular"


def outline_centroid(outline: Outline) -> tuple[float, float]:
    c = polygon_centroid(outline)
    return float(c.x), float(c.y)
