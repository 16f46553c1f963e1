"""The generator's model of one block: objects with geometry and semantic attributes.

The layout fills a :class:`Scene`; the painter draws it, the describer writes referring
expressions about it, and the writer turns it into CityRefer/CityNav records. Everything is in
world metres (x east, y north); rectangles are kept as oriented boxes so vehicles and bays can be
drawn and written as exact footprints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from shapely import LineString, Point, Polygon

from services.simulator.world import AttrValue, GroundTruthObject
from shared.geometry import Bounds, Point2D, polygon_centroid
from shared.schemas.vocab import LandmarkCategory, ObjectClass


@dataclass(frozen=True, slots=True)
class Box:
    """An oriented rectangle: centre, length along ``yaw``, width across it."""

    cx: float
    cy: float
    length: float
    width: float
    yaw: float = 0.0

    def corners(self) -> list[tuple[float, float]]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hl, hw = self.length / 2.0, self.width / 2.0
        out = []
        for u, v in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)):
            out.append((self.cx + u * c - v * s, self.cy + u * s + v * c))
        return out

    @classmethod
    def from_extent(cls, x0: float, y0: float, x1: float, y1: float) -> Box:
        """Axis-aligned box over [x0, x1] × [y0, y1], its length along x."""
        return cls((x0 + x1) / 2.0, (y0 + y1) / 2.0, abs(x1 - x0), abs(y1 - y0), 0.0)

    def extent(self) -> tuple[float, float, float, float]:
        xs = [p[0] for p in self.corners()]
        ys = [p[1] for p in self.corners()]
        return min(xs), min(ys), max(xs), max(ys)


@dataclass(slots=True)
class SceneObject:
    """One entity as the generator knows it (``style`` is for the painter only, never written)."""

    object_class: ObjectClass
    object_type: str
    polygon: list[tuple[float, float]]
    height: float
    name: str = ""
    category: LandmarkCategory | None = None
    yaw: float = 0.0
    attributes: dict[str, AttrValue] = field(default_factory=dict)
    style: dict[str, object] = field(default_factory=dict)
    id: int = -1

    @property
    def position(self) -> tuple[float, float]:
        c = polygon_centroid(self.polygon)
        return c.x, c.y


@dataclass(slots=True)
class Road:
    """A road: a centreline of some width.

    Grid roads are straight (axis ``h`` runs west–east, ``v`` south–north) and keep their line as
    ``axis``/``center``/``lo``/``hi``; other families give an explicit ``centreline`` polyline (then
    ``axis`` is ``""`` and ``lo``/``hi`` are 0 and the line's length). ``kind`` is ``street``,
    ``roundabout`` (``centreline`` is its centre point, ``width`` the carriageway across the ring) or
    ``service``; ``head`` is the radius of a cul-de-sac's turning head at the line's end (0: none).
    """

    name: str
    axis: str
    center: float  # y of an h road, x of a v road
    width: float
    lo: float  # extent along the road
    hi: float
    main: bool = False
    obj: SceneObject | None = None
    centreline: tuple[tuple[float, float], ...] = ()
    kind: str = "street"
    head: float = 0.0
    radius: float = 0.0  # outer radius of a roundabout

    @classmethod
    def polyline(cls, name: str, pts: list[tuple[float, float]], width: float, *, main: bool = False) -> Road:
        line = tuple((float(x), float(y)) for x, y in pts)
        return cls(name, "", 0.0, width, 0.0, LineString(line).length, main, centreline=line)

    @classmethod
    def roundabout(cls, name: str, x: float, y: float, radius: float, width: float) -> Road:
        return cls(name, "", 0.0, width, 0.0, 0.0, centreline=((x, y),), kind="roundabout", radius=radius)

    def half(self) -> float:
        return self.width / 2.0

    def line(self) -> list[tuple[float, float]]:
        """The centreline as a polyline (a grid road's two ends; a roundabout's centre alone)."""
        if self.centreline:
            return list(self.centreline)
        if self.axis == "h":
            return [(self.lo, self.center), (self.hi, self.center)]
        return [(self.center, self.lo), (self.center, self.hi)]

    def footprint(self, extra: float = 0.0) -> Polygon:
        """The carriageway (plus ``extra`` metres each side) as a polygon."""
        if self.kind == "roundabout":
            x, y = self.centreline[0]
            return Point(x, y).buffer(self.radius + extra, quad_segs=8)
        if not self.centreline:
            return Polygon(_band(self, self.half() + extra))
        line = LineString(self.centreline)
        shape = line.buffer(self.half() + extra, cap_style="flat", join_style="round", quad_segs=4)
        if self.head > 0.0:
            shape = shape.union(Point(self.centreline[-1]).buffer(self.head + extra, quad_segs=8))
        return shape if isinstance(shape, Polygon) else Polygon(shape.convex_hull)

    def crosses(self, other: Road) -> Point2D | None:
        if not self.centreline and not other.centreline:
            if self.axis == other.axis:
                return None
            h, v = (self, other) if self.axis == "h" else (other, self)
            if h.lo <= v.center <= h.hi and v.lo <= h.center <= v.hi:
                return Point2D(v.center, h.center)
            return None
        a, b = self.footprint(), other.footprint()
        if a is b or not a.intersects(b):
            return None
        c = a.intersection(b).centroid
        return Point2D(float(c.x), float(c.y))


def _band(r: Road, half: float) -> list[tuple[float, float]]:
    if r.axis == "h":
        return [(r.lo, r.center - half), (r.hi, r.center - half), (r.hi, r.center + half), (r.lo, r.center + half)]
    return [(r.center - half, r.lo), (r.center + half, r.lo), (r.center + half, r.hi), (r.center - half, r.hi)]


def centreline_string(pts: list[tuple[float, float]]) -> str:
    """A polyline as the compact attribute string the checker reads (``x,y;x,y;…``, 0.01 m)."""
    return ";".join(f"{x:.2f},{y:.2f}" for x, y in pts)


def parse_centreline(raw: str) -> list[tuple[float, float]]:
    out = []
    for pair in raw.split(";"):
        x, _, y = pair.partition(",")
        out.append((float(x), float(y)))
    return out


@dataclass(slots=True)
class Scene:
    map_name: str
    bounds: Bounds
    ground_level: float
    objects: list[SceneObject] = field(default_factory=list)
    roads: list[Road] = field(default_factory=list)
    decor: list[SceneObject] = field(default_factory=list)  # painted only (driveways), never written

    def add(self, obj: SceneObject) -> SceneObject:
        obj.id = len(self.objects)
        self.objects.append(obj)
        return obj

    def add_decor(self, obj: SceneObject) -> SceneObject:
        obj.id = -(len(self.decor) + 1)
        self.decor.append(obj)
        return obj

    def named(self) -> list[SceneObject]:
        return [o for o in self.objects if o.name]

    def ground_truth(self) -> list[GroundTruthObject]:
        """The objects as the loader will read them back (rounded like the written files)."""
        return [to_ground_truth(o, self.ground_level) for o in self.objects]


def round_pt(p: tuple[float, float]) -> Point2D:
    return Point2D(round(p[0], 3), round(p[1], 3))


def to_ground_truth(o: SceneObject, ground_level: float) -> GroundTruthObject:
    poly = tuple(round_pt(p) for p in o.polygon)
    c = polygon_centroid(poly)
    xs = [p.x for p in poly]
    ys = [p.y for p in poly]
    return GroundTruthObject(
        id=o.id,
        object_class=o.object_class,
        object_type=o.object_type,
        position=Point2D(round(c.x, 3), round(c.y, 3)),
        z=round(ground_level + o.height / 2.0, 3),
        dimensions=(round(max(xs) - min(xs), 3), round(max(ys) - min(ys), 3), round(o.height, 3)),
        polygon=poly,
        name=o.name,
        yaw=round(o.yaw, 4),
        category=o.category,
        attributes=dict(o.attributes),
    )
