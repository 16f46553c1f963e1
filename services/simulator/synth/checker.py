"""Referring constraints and the checker that proves a description singles out its target.

A description is generated from a list of :class:`Constraint` (class, colour, and relations to
named landmarks or to other objects). :func:`matching` evaluates the constraints against the
ground truth and returns every object that satisfies all of them; :func:`singles_out` is true
when that set is exactly the target. The generator keeps only descriptions that pass, and the
constraints are written next to the text (``processed_descriptions.json``) so any loaded
synthetic dataset can be re-checked (tests do).

Semantics (north-up conventions; distances in metres, between footprints unless said otherwise):

- ``on_road(R)``: the object's centre lies in road R's polygon.
- ``in_lot(L)``: a vehicle whose centre lies in a parking lot named L or serving landmark L.
- ``row(k, n, axis)``: row k (0 = northernmost for west–east rows, westernmost for south–north
  rows) of a lot with n rows.
- ``ordinal(k, end)``: the k-th vehicle (1-based) of its row counted from ``end``.
- ``between(c1, c2)``: its two neighbours in the row (≤ 9 m centre to centre) have colours c1, c2.
- ``next_to(L)``: within 12 m of L with no road in between; ``across_from(L)``: within 50 m of L
  with a road in between; ``side_of(L, d)``: within 40 m of L, bearing from L's centroid within
  ±45° of d; ``in_front_of(L)``/``behind(L)``: beyond L's facade on the side L faces (or the
  other side), within 35 m, not offset sideways beyond L's width + 5 m.
- ``corner(R1, R2)``: the centre within 28 m of the junction of R1 and R2 (where their polygons
  meet; two roads that meet twice, as a crescent does its parent road, have no junction).
- ``fronts(R)``: a house/shop/driveway that faces road R; ``road_side(R, d)``: and is on side d of R;
  ``nth_from_corner(R, R2, k)``: the k-th such building along R counted from its junction with R2
  (same side of R and of R2 as the object).

Roads are polylines: a road object's ``centreline`` attribute (``x,y;x,y;…``) or, for a grid road,
its ``axis``/``center`` and polygon. "Along" a road is arc length on that line (shapely
``project``), a "side" is the sign of the offset from it, and ``road_side(R, d)`` also needs the
offset to point within 50° of d. Kerb rows (vehicles with a ``road``) are ordered along their road,
lot rows by compass. A relation whose road has no line (a roundabout, a loaded map) is False.
- ``has_car(c)``: a vehicle of colour c is parked in the building's driveway; ``in_driveway``:
  the vehicle is parked in a driveway; ``near_vehicle(c, classes)``: another vehicle of that
  colour and class within 7 m (centre to centre).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from enum import StrEnum
from functools import cached_property
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field
from shapely import LineString, Point, Polygon, shortest_line
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from services.simulator.synth.scene import parse_centreline
from services.simulator.world import GroundTruthObject
from shared.geometry import COMPASS_VECTORS, polygon_centroid
from shared.schemas.vocab import VEHICLE_CLASSES, Color, ObjectClass

NEXT_TO_M = 12.0
ACROSS_M = 50.0
SIDE_M = 40.0
FRONT_M = 35.0
CORNER_M = 28.0
NEIGHBOUR_M = 9.0
NEAR_VEHICLE_M = 7.0
ROAD_CROSS_M = 4.0
#: ``road_side``: the largest angle between the offset from the centreline and the named direction.
ROAD_SIDE_DEG = 50.0
#: Buildings counted along a road ("the third house from the corner"): what a person sees as the row.
ROW_KINDS = ("house", "shop", "commercial", "landmark")

Direction = Annotated[str, Field(pattern=r"^(north|south|east|west)$")]


class Kind(StrEnum):
    CLASS = "class"
    COLOR = "color"
    ON_ROAD = "on_road"
    IN_LOT = "in_lot"
    ROW = "row"
    ORDINAL = "ordinal"
    BETWEEN = "between"
    NEXT_TO = "next_to"
    ACROSS_FROM = "across_from"
    SIDE_OF = "side_of"
    IN_FRONT_OF = "in_front_of"
    BEHIND = "behind"
    CORNER = "corner"
    FRONTS = "fronts"
    ROAD_SIDE = "road_side"
    NTH_FROM_CORNER = "nth_from_corner"
    HAS_CAR = "has_car"
    IN_DRIVEWAY = "in_driveway"
    NEAR_VEHICLE = "near_vehicle"


#: The relation kinds (everything but the target's own class and colour).
RELATION_KINDS = tuple(k for k in Kind if k not in (Kind.CLASS, Kind.COLOR))


class Constraint(BaseModel):
    """One referring constraint; which fields matter depends on ``kind``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Kind
    classes: tuple[ObjectClass, ...] = ()
    color: Color | None = None
    colors: tuple[Color, ...] = ()
    landmark: str | None = None
    road: str | None = None
    road2: str | None = None
    direction: Direction | None = None
    axis: Annotated[str, Field(pattern=r"^(h|v)$")] | None = None
    index: int | None = None
    count: int | None = None

    def to_json(self) -> dict[str, object]:
        return self.model_dump(mode="json", exclude_defaults=True)


class GroundTruth:
    """Indexes over a map's objects for the predicates (shapes and rows are built lazily)."""

    def __init__(self, objects: Sequence[GroundTruthObject]) -> None:
        self.objects = list(objects)
        self.by_id = {o.id: o for o in self.objects}
        self.named: dict[str, GroundTruthObject] = {}
        for o in self.objects:
            if o.name:
                cur = self.named.get(o.name)
                if cur is None or _area(o) > _area(cur):
                    self.named[o.name] = o
        self._shapes: dict[int, Polygon] = {}
        self._lines: dict[str, LineString | None] = {}
        self._offsets: dict[tuple[str, int], tuple[float, float, float, float] | None] = {}
        self._sorted: dict[tuple[str, str], list[GroundTruthObject]] = {}

    def shape(self, o: GroundTruthObject) -> Polygon:
        s = self._shapes.get(o.id)
        if s is None:
            s = Polygon(o.polygon).buffer(0)
            self._shapes[o.id] = s
        return s

    @cached_property
    def roads(self) -> BaseGeometry:
        return unary_union([self.shape(o) for o in self.objects if o.object_class is ObjectClass.ROAD])

    @cached_property
    def vehicles(self) -> list[GroundTruthObject]:
        return [o for o in self.objects if o.object_class in VEHICLE_CLASSES]

    @cached_property
    def rows(self) -> dict[str, list[GroundTruthObject]]:
        out: dict[str, list[GroundTruthObject]] = {}
        for v in self.vehicles:
            rid = v.attr("row_id")
            if isinstance(rid, str) and rid:
                out.setdefault(rid, []).append(v)
        return out

    @cached_property
    def driveway_cars(self) -> dict[int, list[GroundTruthObject]]:
        out: dict[int, list[GroundTruthObject]] = {}
        for v in self.vehicles:
            house = v.attr("house")
            if isinstance(house, int):
                out.setdefault(house, []).append(v)
        return out

    def junction(self, r1: str, r2: str) -> Point | None:
        a, b = self.named.get(r1), self.named.get(r2)
        if a is None or b is None:
            return None
        inter = self.shape(a).intersection(self.shape(b))
        if inter.is_empty or not isinstance(inter, Polygon):
            return None  # apart, or meeting more than once (no one junction to name)
        c = inter.centroid
        return Point(c.x, c.y)

    def lots_of(self, landmark: str) -> list[GroundTruthObject]:
        return [
            o
            for o in self.objects
            if o.object_class is ObjectClass.PARKING_LOT and (o.name == landmark or o.attr("serves") == landmark)
        ]

    def crosses_road(self, a: BaseGeometry, b: BaseGeometry) -> bool:
        line = shortest_line(a, b)
        if line is None or line.length == 0.0:
            return False
        return bool(line.intersection(self.roads).length >= ROAD_CROSS_M)

    def line_of(self, road: str) -> LineString | None:
        """The centreline of the named road, or None when it has none (not a road, a roundabout)."""
        if road not in self._lines:
            self._lines[road] = _centreline(self.named.get(road))
        return self._lines[road]

    def offset(self, road: str, o: GroundTruthObject) -> tuple[float, float, float, float] | None:
        """(along, signed offset, dx, dy) of ``o``'s centre from the road's centreline (+: left of it)."""
        key = (road, o.id)
        if key not in self._offsets:
            line = self.line_of(road)
            self._offsets[key] = None if line is None else centreline_offset(line, o.position.x, o.position.y)
        return self._offsets[key]

    def sorted_row(self, o: GroundTruthObject, end: str) -> list[GroundTruthObject]:
        """The object's row ordered from ``end`` (west/east for h rows, north/south for v rows).

        A kerb row follows its road: it is ordered along the centreline, starting at whichever of
        its two ends lies further towards ``end``.
        """
        rid = str(o.attr("row_id", ""))
        cached = self._sorted.get((rid, end))
        if cached is not None:
            return cached
        row = self.rows.get(rid, [])
        key: Callable[[GroundTruthObject], float] = {
            "west": lambda v: v.position.x,
            "east": lambda v: -v.position.x,
            "north": lambda v: -v.position.y,
            "south": lambda v: v.position.y,
        }[end]
        road = str(row[0].attr("road", "")) if row else ""
        along = [self.offset(road, v) for v in row] if road and all(v.attr("road") == road for v in row) else []
        if along and all(a is not None for a in along):
            s = {v.id: a[0] for v, a in zip(row, along, strict=True) if a is not None}
            out = sorted(row, key=lambda v: (s[v.id], v.id))
            if key(out[0]) > key(out[-1]):
                out.reverse()
        else:
            out = sorted(row, key=lambda v: (key(v), v.id))
        self._sorted[(rid, end)] = out
        return out


def _centreline(road: GroundTruthObject | None) -> LineString | None:
    if road is None or road.object_class is not ObjectClass.ROAD:
        return None
    raw = road.attr("centreline")
    if isinstance(raw, str) and raw:
        pts = parse_centreline(raw)
        return LineString(pts) if len(pts) >= 2 else None
    axis, center = road.attr("axis"), road.attr("center")
    if axis not in ("h", "v") or len(road.polygon) < 3:
        return None
    xs, ys = [p.x for p in road.polygon], [p.y for p in road.polygon]
    if axis == "h":
        c = float(center) if isinstance(center, (int, float)) else (min(ys) + max(ys)) / 2.0
        return LineString([(min(xs), c), (max(xs), c)])
    c = float(center) if isinstance(center, (int, float)) else (min(xs) + max(xs)) / 2.0
    return LineString([(c, min(ys)), (c, max(ys))])


def centreline_offset(line: LineString, x: float, y: float) -> tuple[float, float, float, float]:
    """(arc length of the nearest point, signed distance, dx, dy) of (x, y) from ``line``.

    The sign is + on the left of the line's direction; (dx, dy) runs from the nearest point to (x, y).
    """
    s = float(line.project(Point(x, y)))
    q = line.interpolate(s)
    a, b = line.interpolate(max(0.0, s - 0.5)), line.interpolate(min(line.length, s + 0.5))
    tx, ty = float(b.x - a.x), float(b.y - a.y)
    dx, dy = x - float(q.x), y - float(q.y)
    d = math.hypot(dx, dy)
    return s, math.copysign(d, tx * dy - ty * dx), dx, dy


def _area(o: GroundTruthObject) -> float:
    return abs(Polygon(o.polygon).area) if len(o.polygon) >= 3 else 0.0


def _color_of(o: GroundTruthObject) -> object:
    return o.attr("roof_color") if o.object_class is ObjectClass.BUILDING else o.attr("color")


def _center(o: GroundTruthObject) -> Point:
    return Point(o.position.x, o.position.y)


def _landmark(gt: GroundTruth, c: Constraint) -> GroundTruthObject | None:
    return gt.named.get(c.landmark or "")


# --- predicates -------------------------------------------------------------------------------

Predicate = Callable[[GroundTruthObject, Constraint, GroundTruth], bool]


def _class(o: GroundTruthObject, c: Constraint, _gt: GroundTruth) -> bool:
    return o.object_class in c.classes and not o.name


def _color(o: GroundTruthObject, c: Constraint, _gt: GroundTruth) -> bool:
    return c.color is not None and _color_of(o) == c.color.value


def _on_road(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    road = gt.named.get(c.road or "")
    return road is not None and gt.shape(road).buffer(0.3).contains(_center(o))


def _in_lot(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    if o.object_class not in VEHICLE_CLASSES:
        return False
    return any(gt.shape(lot).contains(_center(o)) for lot in gt.lots_of(c.landmark or ""))


def _row(o: GroundTruthObject, c: Constraint, _gt: GroundTruth) -> bool:
    return o.attr("row") == c.index and o.attr("rows") == c.count and o.attr("row_axis") == c.axis


def _ordinal(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    if c.direction is None or c.index is None or not o.attr("row_id"):
        return False
    row = gt.sorted_row(o, c.direction)
    return len(row) >= c.index and row[c.index - 1].id == o.id


def row_neighbours(o: GroundTruthObject, gt: GroundTruth) -> list[GroundTruthObject]:
    """The vehicles directly beside ``o`` in its row (0, 1 or 2 of them, within 9 m)."""
    if not o.attr("row_id"):
        return []
    axis = o.attr("row_axis")
    row = gt.sorted_row(o, "west" if axis == "h" else "north")
    i = next(k for k, v in enumerate(row) if v.id == o.id)
    out = []
    for j in (i - 1, i + 1):
        if 0 <= j < len(row):
            v = row[j]
            if math.hypot(v.position.x - o.position.x, v.position.y - o.position.y) <= NEIGHBOUR_M:
                out.append(v)
    return out


def _between(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    nb = row_neighbours(o, gt)
    if len(nb) != 2:
        return False
    return sorted(str(v.attr("color")) for v in nb) == sorted(col.value for col in c.colors)


def _next_to(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    lm = _landmark(gt, c)
    if lm is None or lm.id == o.id:
        return False
    a, b = gt.shape(o), gt.shape(lm)
    return bool(a.distance(b) <= NEXT_TO_M) and not gt.crosses_road(a, b)


def _across_from(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    lm = _landmark(gt, c)
    if lm is None or lm.id == o.id or lm.object_class is ObjectClass.ROAD:
        return False
    a, b = gt.shape(o), gt.shape(lm)
    if gt.roads.contains(_center(o)):
        return False
    return bool(a.distance(b) <= ACROSS_M) and gt.crosses_road(a, b)


def _side_of(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    lm = _landmark(gt, c)
    if lm is None or lm.id == o.id or c.direction is None:
        return False
    if gt.shape(o).distance(gt.shape(lm)) > SIDE_M:
        return False
    cen = polygon_centroid(lm.polygon)
    ang = math.atan2(o.position.y - cen.y, o.position.x - cen.x)
    dx, dy = COMPASS_VECTORS[c.direction]
    diff = abs((ang - math.atan2(dy, dx) + math.pi) % (2 * math.pi) - math.pi)
    return diff <= math.pi / 4


def _frontness(o: GroundTruthObject, lm: GroundTruthObject) -> tuple[float, float, float, float] | None:
    """(along, lateral, half depth, half width) of ``o`` in the frame of the landmark's facing."""
    facing, facing_yaw = lm.attr("facing"), lm.attr("facing_yaw")
    if isinstance(facing_yaw, float):  # a building set at an angle to the compass faces its street
        fx, fy = math.cos(facing_yaw), math.sin(facing_yaw)
    elif isinstance(facing, str) and facing in COMPASS_VECTORS:
        fx, fy = COMPASS_VECTORS[facing]
    else:
        return None
    cen = polygon_centroid(lm.polygon)
    along = [(p.x - cen.x) * fx + (p.y - cen.y) * fy for p in lm.polygon]
    lateral = [-(p.x - cen.x) * fy + (p.y - cen.y) * fx for p in lm.polygon]
    dx, dy = o.position.x - cen.x, o.position.y - cen.y
    return dx * fx + dy * fy, -dx * fy + dy * fx, max(along), max(abs(v) for v in lateral)


def _in_front_of(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    lm = _landmark(gt, c)
    f = _frontness(o, lm) if lm is not None and lm.id != o.id else None
    if f is None:
        return False
    along, lateral, depth, width = f
    return depth < along <= depth + FRONT_M and abs(lateral) <= width + 5.0


def _behind(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    lm = _landmark(gt, c)
    f = _frontness(o, lm) if lm is not None and lm.id != o.id else None
    if f is None:
        return False
    along, lateral, depth, width = f
    return -depth - FRONT_M <= along < -depth and abs(lateral) <= width + 5.0


def _corner(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    j = gt.junction(c.road or "", c.road2 or "")
    return j is not None and bool(_center(o).distance(j) <= CORNER_M)


def _fronts(o: GroundTruthObject, c: Constraint, _gt: GroundTruth) -> bool:
    return bool(c.road) and o.attr("road") == c.road


def _road_side(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    if not c.road or c.direction is None or o.attr("road") != c.road or o.attr("road_side") != c.direction:
        return False
    off = gt.offset(c.road, o)
    if off is None or abs(off[1]) < 0.5:
        return False
    ux, uy = COMPASS_VECTORS[c.direction]
    cos = (off[2] * ux + off[3] * uy) / math.hypot(off[2], off[3])
    return cos >= math.cos(math.radians(ROAD_SIDE_DEG))


def house_rank_from_corner(o: GroundTruthObject, road: str, road2: str, gt: GroundTruth) -> int | None:
    """1-based rank of building ``o`` along ``road`` from its junction with ``road2`` (same sides)."""
    j = gt.junction(road, road2)
    if j is None or o.attr("road") != road or o.attr("kind") not in ROW_KINDS:
        return None
    line = gt.line_of(road)
    mine = gt.offset(road, o)
    if line is None or mine is None:
        return None
    s_j = float(line.project(j))

    def along(v: GroundTruthObject) -> float:
        off = gt.offset(road, v)
        return off[0] - s_j if off is not None else math.inf

    sign = math.copysign(1.0, along(o))
    side = math.copysign(1.0, mine[1])
    if _junction_between(gt, road, road2, line, s_j, along(o)):
        return None  # nobody counts houses "from the corner" across another junction
    peers = []
    for v in gt.objects:
        if v.object_class is not ObjectClass.BUILDING or v.attr("road") != road or v.attr("kind") not in ROW_KINDS:
            continue
        off = gt.offset(road, v)
        if off is not None and math.copysign(1.0, off[1]) == side and math.copysign(1.0, along(v)) == sign:
            peers.append(v)
    peers.sort(key=lambda v: (abs(along(v)), v.id))
    return next(i + 1 for i, v in enumerate(peers) if v.id == o.id)


def _junction_between(gt: GroundTruth, road: str, road2: str, line: LineString, s_j: float, d: float) -> bool:
    """Does another road cross ``road`` between its junction with ``road2`` and a point ``d`` along it?"""
    for name in gt.named:
        if name in (road, road2) or gt.named[name].object_class is not ObjectClass.ROAD:
            continue
        k = gt.junction(road, name)
        if k is None:
            continue
        dk = float(line.project(k)) - s_j
        if 0.0 < dk * math.copysign(1.0, d) < abs(d):
            return True
    return False


def _nth_from_corner(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    if o.object_class is not ObjectClass.BUILDING or c.index is None:
        return False
    return house_rank_from_corner(o, c.road or "", c.road2 or "", gt) == c.index


def _has_car(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    return any(v.attr("color") == (c.color.value if c.color else None) for v in gt.driveway_cars.get(o.id, []))


def _in_driveway(o: GroundTruthObject, _c: Constraint, _gt: GroundTruth) -> bool:
    return o.attr("parked") == "driveway"


def _near_vehicle(o: GroundTruthObject, c: Constraint, gt: GroundTruth) -> bool:
    classes = c.classes or (ObjectClass.CAR,)
    for v in gt.vehicles:
        if v.id == o.id or v.object_class not in classes or v.attr("color") != (c.color.value if c.color else None):
            continue
        if math.hypot(v.position.x - o.position.x, v.position.y - o.position.y) <= NEAR_VEHICLE_M:
            return True
    return False


PREDICATES: dict[Kind, Predicate] = {
    Kind.CLASS: _class,
    Kind.COLOR: _color,
    Kind.ON_ROAD: _on_road,
    Kind.IN_LOT: _in_lot,
    Kind.ROW: _row,
    Kind.ORDINAL: _ordinal,
    Kind.BETWEEN: _between,
    Kind.NEXT_TO: _next_to,
    Kind.ACROSS_FROM: _across_from,
    Kind.SIDE_OF: _side_of,
    Kind.IN_FRONT_OF: _in_front_of,
    Kind.BEHIND: _behind,
    Kind.CORNER: _corner,
    Kind.FRONTS: _fronts,
    Kind.ROAD_SIDE: _road_side,
    Kind.NTH_FROM_CORNER: _nth_from_corner,
    Kind.HAS_CAR: _has_car,
    Kind.IN_DRIVEWAY: _in_driveway,
    Kind.NEAR_VEHICLE: _near_vehicle,
}
#: Cheap attribute tests run first so the geometric ones see few candidates.
_COST = {Kind.CLASS: 0, Kind.COLOR: 1, Kind.FRONTS: 1, Kind.ROAD_SIDE: 1, Kind.IN_DRIVEWAY: 1, Kind.ROW: 1}


def matching(constraints: Iterable[Constraint], gt: GroundTruth) -> list[int]:
    """Ids of every object satisfying all constraints (the empty list when none do)."""
    cs = sorted(constraints, key=lambda c: _COST.get(c.kind, 5))
    candidates = gt.objects
    for c in cs:
        pred = PREDICATES[c.kind]
        candidates = [o for o in candidates if pred(o, c, gt)]
        if not candidates:
            break
    return sorted(o.id for o in candidates)


def singles_out(constraints: Sequence[Constraint], gt: GroundTruth, target_id: int) -> bool:
    """True when the constraints hold for the target and for no other object."""
    return matching(constraints, gt) == [target_id]


def holds(constraint: Constraint, obj: GroundTruthObject, gt: GroundTruth) -> bool:
    return PREDICATES[constraint.kind](obj, constraint, gt)


def parse_constraints(raw: Iterable[object]) -> list[Constraint]:
    return [Constraint.model_validate(r) for r in raw]
