"""Rule edges: the relations the HSG derives from geometry (paper eq. 4 and the appendix vocabulary).

Every rule is a pure function of the two nodes' current geometry, so the edge set is a function of
the node states: an incremental update and a rebuild from a snapshot give the same graph. The last
section holds the landmark-relative predicates the query evaluates on demand (a house *fronting* a
road, a lot *in front of* a building, *across the road from* it, *on the north side of* it): they
need the roads of the map and are asked about a handful of candidates, so they are not edges.

Reading of an edge ``u —R→ v``: v is in R(u) — ``contains(u)`` is what u contains, ``north_of(u)`` is
what lies north of u, ``adjacent_to(u)`` what lies beside u, ``near_corner(u)`` what is near one of
u's corners, ``part_of(u)`` what u is part of. So ``get_child_nodes(relation_type=R)`` on u returns
R(u), and "x is R of y" holds when there is an edge y —R→ x.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from services.memory.hsg.nodes import VEHICLE_CLASSES, LandmarkNode, Node, ObjectNode
from shared.geometry import COMPASS_8, COMPASS_VECTORS, compass8
from shared.schemas.vocab import EdgeRelation, ObjectClass
from shared.settings.memory import RelationParams

DIRECTION: dict[str, EdgeRelation] = {
    "east": EdgeRelation.EAST_OF,
    "northeast": EdgeRelation.NORTHEAST_OF,
    "north": EdgeRelation.NORTH_OF,
    "northwest": EdgeRelation.NORTHWEST_OF,
    "west": EdgeRelation.WEST_OF,
    "southwest": EdgeRelation.SOUTHWEST_OF,
    "south": EdgeRelation.SOUTH_OF,
    "southeast": EdgeRelation.SOUTHEAST_OF,
}
OPPOSITE: dict[EdgeRelation, EdgeRelation] = {
    EdgeRelation.EAST_OF: EdgeRelation.WEST_OF,
    EdgeRelation.WEST_OF: EdgeRelation.EAST_OF,
    EdgeRelation.NORTH_OF: EdgeRelation.SOUTH_OF,
    EdgeRelation.SOUTH_OF: EdgeRelation.NORTH_OF,
    EdgeRelation.NORTHEAST_OF: EdgeRelation.SOUTHWEST_OF,
    EdgeRelation.SOUTHWEST_OF: EdgeRelation.NORTHEAST_OF,
    EdgeRelation.NORTHWEST_OF: EdgeRelation.SOUTHEAST_OF,
    EdgeRelation.SOUTHEAST_OF: EdgeRelation.NORTHWEST_OF,
}
DIRECTIONS = frozenset(OPPOSITE)
#: Relations that hold both ways (stored as two edges).
SYMMETRIC = frozenset({EdgeRelation.ADJACENT_TO, EdgeRelation.SAME_ROW, EdgeRelation.ACROSS_FROM})
#: Relations the object rules own (refreshed when an object changes); same_row belongs to rows.
OBJECT_RULE_RELATIONS = frozenset(
    {EdgeRelation.ADJACENT_TO, EdgeRelation.ACROSS_FROM, EdgeRelation.CONTAINS, EdgeRelation.NEAR_CORNER, *DIRECTIONS}
)


#: Extended objects that hold vehicles: a parking lot seen by perception contains the cars in it.
CONTAINER_CLASSES = frozenset({ObjectClass.PARKING_LOT, ObjectClass.GROUND})


def direction_of(dx: float, dy: float) -> EdgeRelation:
    """The 8-way relation of a displacement: the target lies ``…_of`` the source."""
    return DIRECTION[compass8(dx, dy)]


def neighbour_directions(rel: EdgeRelation) -> tuple[EdgeRelation, EdgeRelation]:
    """The two 45°-adjacent directions (for query relaxation)."""
    order = [DIRECTION[n] for n in COMPASS_8]
    i = order.index(rel)
    return order[(i - 1) % 8], order[(i + 1) % 8]


# --- landmark → object ---------------------------------------------------------------------


def landmark_object_relations(
    obj: ObjectNode,
    landmarks: list[LandmarkNode],
    geoms: NDArray[np.object_],
    corners: NDArray[np.object_],
    p: RelationParams,
) -> list[tuple[str, EdgeRelation]]:
    """(landmark id, relation) for the candidate landmarks (vectorised over them)."""
    if not landmarks:
        return []
    gaps = shapely.distance(obj.geom, geoms)
    out: list[tuple[str, EdgeRelation]] = []
    touching = np.flatnonzero(gaps <= 0.0)
    fractions = np.zeros(len(landmarks))
    if len(touching) and obj.area > 0:
        covered = shapely.covers(geoms[touching], obj.geom)  # prepared geometries: the common case, cheap
        fractions[touching[covered]] = 1.0
        partial = touching[~covered]
        if len(partial):
            fractions[partial] = shapely.area(shapely.intersection(obj.geom, geoms[partial])) / obj.area
    has_corners = np.array([len(lm.corners) > 0 for lm in landmarks])
    corner_d = np.full(len(landmarks), np.inf)
    if has_corners.any():
        corner_d[has_corners] = shapely.distance(obj.geom, corners[has_corners])
    point = shapely.Point(obj.centroid)
    outside = np.flatnonzero(fractions < p.contains_min_fraction)
    starts: dict[int, tuple[float, float]] = {}
    if len(outside):
        lines = shapely.shortest_line(geoms[outside], point)
        coords = shapely.get_coordinates(lines).reshape(-1, 2, 2)
        for k, idx in enumerate(outside.tolist()):
            starts[idx] = (float(coords[k, 0, 0]), float(coords[k, 0, 1]))
    for i, lm in enumerate(landmarks):
        gap = float(gaps[i])
        contained = fractions[i] >= p.contains_min_fraction
        if contained:
            out.append((lm.id, EdgeRelation.CONTAINS))
        elif gap <= p.landmark_adjacent_m:
            out.append((lm.id, EdgeRelation.ADJACENT_TO))
        if corner_d[i] <= p.corner_radius_m and gap <= p.corner_max_gap_m:
            out.append((lm.id, EdgeRelation.NEAR_CORNER))
        if not contained and gap <= p.landmark_direction_m:
            sx, sy = starts[i]
            dx, dy = obj.centroid[0] - sx, obj.centroid[1] - sy
            if dx * dx + dy * dy < 1e-12:  # the centroid lies on the outline: use the landmark centroid
                dx, dy = obj.centroid[0] - lm.centroid[0], obj.centroid[1] - lm.centroid[1]
            out.append((lm.id, direction_of(dx, dy)))
    return out


# --- object ↔ object -----------------------------------------------------------------------

_ORDER = [DIRECTION[n] for n in COMPASS_8]


def neighbour_relations(
    node: ObjectNode, others: list[ObjectNode], p: RelationParams
) -> tuple[list[tuple[str, str, EdgeRelation]], list[str]]:
    """Edges between ``node`` and each neighbour (both directions listed), and its row links.

    Vectorised over the neighbours. Each pair is computed from its lower-``seq`` member to the
    higher one, whichever of the two is being refreshed, so a pair's edges are the same whether
    they were last computed from one side or from the other (the graph stays a function of states).

    - ``adjacent_to``: outlines within ``object_adjacent_m``;
    - a direction (and its opposite): centroids within ``object_direction_m``;
    - rows (vehicles only, headings within ``row_heading_tol_deg`` of each other, offsets measured
      along and across their mean axis): side by side (along ≤ ``row_side_offset_m``, across ≤
      ``row_side_spacing_m``) or nose to tail (across ≤ ``row_inline_offset_m``, bumper gap ≤
      ``row_inline_gap_m``);
    - ``across_from``: parallel vehicles nose to nose over an aisle (along within
      [``across_min_m``, ``across_max_m``], across ≤ ``across_lateral_m``), not in one row;
    - ``contains``: a container object (a parking lot, open ground) holds the vehicles whose
      centroid lies inside it, so "the cars in the lot next to X" is a chain of child steps.
    """
    k = len(others)
    if k == 0:
        return [], []
    cols = np.array(
        [
            (o.centroid[0], o.centroid[1], o.seq, o.radius, o.heading, o.length, o.object_class in VEHICLE_CLASSES)
            for o in others
        ],
        dtype=np.float64,
    )
    ox, oy, radii, oh, ol = cols[:, 0], cols[:, 1], cols[:, 3], cols[:, 4], cols[:, 5]
    first = cols[:, 2] > node.seq  # node is the lower one of the pair
    sign = np.where(first, 1.0, -1.0)
    dx, dy = (ox - node.centroid[0]) * sign, (oy - node.centroid[1]) * sign  # lower → higher
    dist = np.hypot(dx, dy)
    # gaps between outlines, only where they can be small enough to matter
    gaps = np.full(k, np.inf)
    near = np.flatnonzero(dist <= node.radius + radii + p.object_adjacent_m)
    if len(near):
        mine = np.array([node.geom] * len(near), dtype=object)
        theirs = np.array([others[i].geom for i in near.tolist()], dtype=object)
        lo = first[near]
        gaps[near] = shapely.distance(np.where(lo, mine, theirs), np.where(lo, theirs, mine))
    adjacent = gaps <= p.object_adjacent_m
    directed = (dist <= p.object_direction_m) & (dist > 1e-9)
    bins = np.round(np.arctan2(dy, dx) / (math.pi / 4)).astype(np.int64) % 8
    # rows and aisles
    linked = np.zeros(k, dtype=bool)
    across = np.zeros(k, dtype=bool)
    if node.object_class in VEHICLE_CLASSES:
        veh = cols[:, 6] > 0
        ha, hb = np.where(first, node.heading, oh), np.where(first, oh, node.heading)
        delta = (hb - ha + math.pi / 2) % math.pi - math.pi / 2
        mean = ha + delta / 2
        ux, uy = np.cos(mean), np.sin(mean)
        along, side = np.abs(dx * ux + dy * uy), np.abs(dy * ux - dx * uy)
        parallel = veh & (np.abs(delta) <= math.radians(p.row_heading_tol_deg))
        abreast = (along <= p.row_side_offset_m) & (side <= p.row_side_spacing_m)
        inline = (side <= p.row_inline_offset_m) & (along <= (node.length + ol) / 2 + p.row_inline_gap_m)
        linked = parallel & (abreast | inline)
        facing = (along >= p.across_min_m) & (along <= p.across_max_m) & (side <= p.across_lateral_m)
        across = parallel & facing & ~linked
    edges = _containment(node, others, cols[:, 6] > 0)
    for i in np.flatnonzero(adjacent | directed | across).tolist():
        o = others[i]
        a, b = (node.id, o.id) if first[i] else (o.id, node.id)
        if adjacent[i]:
            edges += [(a, b, EdgeRelation.ADJACENT_TO), (b, a, EdgeRelation.ADJACENT_TO)]
        if directed[i]:
            rel = _ORDER[bins[i]]
            edges += [(a, b, rel), (b, a, OPPOSITE[rel])]
        if across[i]:
            edges += [(a, b, EdgeRelation.ACROSS_FROM), (b, a, EdgeRelation.ACROSS_FROM)]
    return edges, [others[i].id for i in np.flatnonzero(linked).tolist()]


def _containment(
    node: ObjectNode, others: list[ObjectNode], vehicles: NDArray[np.bool_]
) -> list[tuple[str, str, EdgeRelation]]:
    """``container —contains→ vehicle`` edges between ``node`` and its neighbours (either role)."""
    if node.object_class in CONTAINER_CLASSES:
        idx = np.flatnonzero(vehicles)
        if not len(idx):
            return []
        pts = np.array([others[i].centroid for i in idx.tolist()], dtype=np.float64)
        inside = shapely.contains_xy(node.geom, pts[:, 0], pts[:, 1])
        return [(node.id, others[i].id, EdgeRelation.CONTAINS) for i in idx[inside].tolist()]
    if node.object_class not in VEHICLE_CLASSES:
        return []
    holders = [o for o in others if o.object_class in CONTAINER_CLASSES]
    if not holders:
        return []
    geoms = np.array([o.geom for o in holders], dtype=object)
    inside = shapely.contains_xy(geoms, node.centroid[0], node.centroid[1])
    return [(o.id, node.id, EdgeRelation.CONTAINS) for o, hit in zip(holders, inside.tolist(), strict=True) if hit]


# --- landmark ↔ landmark (static) ----------------------------------------------------------


def landmark_pair_relations(a: LandmarkNode, b: LandmarkNode, p: RelationParams) -> list[tuple[str, str, EdgeRelation]]:
    """Edges between two landmarks: containment, adjacency, and directions from each outline."""
    out: list[tuple[str, str, EdgeRelation]] = []
    gap = float(shapely.distance(a.geom, b.geom))
    inter = float(shapely.area(shapely.intersection(a.geom, b.geom))) if gap <= 0 else 0.0
    a_in_b = a.area > 0 and inter / a.area >= p.contains_min_fraction and a.area < b.area
    b_in_a = b.area > 0 and inter / b.area >= p.contains_min_fraction and b.area < a.area
    if b_in_a:
        out.append((a.id, b.id, EdgeRelation.CONTAINS))
    if a_in_b:
        out.append((b.id, a.id, EdgeRelation.CONTAINS))
    if not (a_in_b or b_in_a) and gap <= p.landmark_adjacent_m:
        out += [(a.id, b.id, EdgeRelation.ADJACENT_TO), (b.id, a.id, EdgeRelation.ADJACENT_TO)]
    if not (a_in_b or b_in_a) and gap <= p.landmark_direction_m:
        for src, dst in ((a, b), (b, a)):
            c = shapely.Point(dst.centroid)
            if src.geom.contains(c):
                continue
            line = shapely.shortest_line(src.geom, c)
            (sx, sy), _ = shapely.get_coordinates(line)
            out.append((src.id, dst.id, direction_of(dst.centroid[0] - sx, dst.centroid[1] - sy)))
    return out


# --- landmark-relative predicates (evaluated by the query) -------------------------------------

#: A landmark this many times longer than wide is a line (a road): its sides are half-planes.
ELONGATED_ASPECT = 3.0
#: "in front of"/"behind": up to this far beyond the facade, at most this far past its ends.
FRONT_REACH_M = 35.0
FRONT_LATERAL_M = 5.0
#: "across the road from": within this distance, with at least ROAD_CROSS_M of road in between.
ACROSS_ROAD_M = 50.0
ROAD_CROSS_M = 4.0
#: "a house with a car in the driveway": the car's centroid within this distance of the house.
WITH_M = 8.0
#: Buildings that *front* a road stand in its front row: in reach of it, not hidden behind another
#: building, and no outbuilding smaller than FRONT_MIN_AREA_M2. A corner building sees two roads: it
#: belongs to the one along which it has a row neighbour (beside it within ROW_BESIDE_M, set back
#: within SETBACK_TOL_M as far), and when that does not decide, to the one it is set back farther from
#: (a corner house shows the side street its side wall, closer than its front is to its own road).
FRONT_MIN_AREA_M2 = 15.0
#: Only a building about as large (this fraction of its area or more) hides another from the road: a
#: house hides its shed, but a car or a paved yard that perception took for a small roof in front of a
#: house does not take the house out of the front row.
BLOCKER_AREA = 0.8
SETBACK_TOL_M = 2.5
ROW_BESIDE_M = 4.0


def principal_axes(node: Node) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """(long axis, short axis, aspect ratio) of a node's minimum rotated rectangle."""
    rect = shapely.minimum_rotated_rectangle(node.geom)
    pts = np.asarray(shapely.get_coordinates(rect), dtype=np.float64)[:4]
    if len(pts) < 4:
        return np.array([1.0, 0.0]), np.array([0.0, 1.0]), 1.0
    e1, e2 = pts[1] - pts[0], pts[2] - pts[1]
    n1, n2 = float(np.hypot(*e1)), float(np.hypot(*e2))
    if n1 < n2:
        e1, e2, n1, n2 = e2, e1, n2, n1
    if n1 <= 1e-9:
        return np.array([1.0, 0.0]), np.array([0.0, 1.0]), 1.0
    long_axis = e1 / n1
    return long_axis, np.array([-long_axis[1], long_axis[0]]), n1 / max(n2, 1e-9)


def _nearest_point(geom: shapely.Geometry, x: float, y: float) -> tuple[float, float]:
    """The point of ``geom``'s outline nearest to (x, y) (the point itself when it lies inside)."""
    p = shapely.Point(x, y)
    if geom.contains(p):
        return x, y
    (px, py), _ = shapely.get_coordinates(shapely.shortest_line(geom.boundary, p))
    return float(px), float(py)


def on_side(landmark: Node, point: tuple[float, float], direction: str, half_width_deg: float = 45.0) -> bool:
    """Is ``point`` on the ``direction`` side of the landmark ("north of the Co-op", "the south side of
    Queens Way")? The bearing is taken from the landmark's centroid, or for a line-like landmark
    (a road) from its nearest outline point, and must be within ``half_width_deg`` of the direction."""
    _, _, aspect = principal_axes(landmark)
    if aspect >= ELONGATED_ASPECT:
        ox, oy = _nearest_point(landmark.geom, *point)
    else:
        ox, oy = landmark.centroid
    dx, dy = point[0] - ox, point[1] - oy
    n = math.hypot(dx, dy)
    if n < 1e-9:
        return False
    ux, uy = COMPASS_VECTORS[direction]
    return (dx * ux + dy * uy) / n >= math.cos(math.radians(half_width_deg)) - 1e-12


def facing(landmark: Node, roads: shapely.Geometry | None) -> NDArray[np.float64] | None:
    """The unit normal of the landmark's facade that faces its nearest road (None without roads)."""
    if roads is None or roads.is_empty:
        return None
    c = shapely.Point(landmark.centroid)
    (_, _), (rx, ry) = shapely.get_coordinates(shapely.shortest_line(c, roads))
    v = np.array([rx - landmark.centroid[0], ry - landmark.centroid[1]])
    if float(np.hypot(*v)) < 1e-9:
        return None
    long_axis, short_axis, _ = principal_axes(landmark)
    axis = max((long_axis, -long_axis, short_axis, -short_axis), key=lambda a: float(np.dot(a, v)))
    return np.asarray(axis, dtype=np.float64)


def frontness(
    landmark: Node, point: tuple[float, float], front: NDArray[np.float64]
) -> tuple[float, float, float, float]:
    """(along, lateral, half depth, half width) of a point in the landmark's facing frame."""
    c = np.asarray(landmark.centroid)
    side = np.array([-front[1], front[0]])
    rel = landmark.outline - c
    along = rel @ front
    lateral = rel @ side
    d = np.asarray(point) - c
    return float(d @ front), float(d @ side), float(along.max()), float(np.abs(lateral).max())


def in_front(landmark: Node, point: tuple[float, float], front: NDArray[np.float64], behind: bool = False) -> bool:
    """Beyond the facade (or the back, ``behind``) by at most FRONT_REACH_M, not far past its ends."""
    along, lateral, depth, width = frontness(landmark, point, -front if behind else front)
    return depth < along <= depth + FRONT_REACH_M and abs(lateral) <= width + FRONT_LATERAL_M


def crosses_road(a: shapely.Geometry, b: shapely.Geometry, roads: shapely.Geometry | None) -> bool:
    """Does the shortest segment between two outlines run over a road for ROAD_CROSS_M or more?"""
    if roads is None or roads.is_empty:
        return False
    line = shapely.shortest_line(a, b)
    if line is None or line.length == 0.0:
        return False
    return bool(line.intersection(roads).length >= ROAD_CROSS_M)


def meeting_point(a: shapely.Geometry, b: shapely.Geometry) -> shapely.Geometry:
    """Where two landmarks meet: their overlap (a road junction), else the middle of the gap."""
    inter = shapely.intersection(a, b)
    if not inter.is_empty and inter.area > 0:
        return inter
    line = shapely.shortest_line(a, b)
    return shapely.line_interpolate_point(line, 0.5, normalized=True)


def unblocked(node: Node, target: shapely.Geometry, blockers: list[Node]) -> bool:
    """Does the segment from the node's centroid to its nearest point of ``target`` avoid every blocker?"""
    x, y = node.centroid
    px, py = _nearest_point(target, x, y)
    if (px, py) == (x, y):
        return True
    seg = shapely.LineString([(x, y), (px, py)])
    return not any(seg.crosses(b.geom) or seg.within(b.geom) for b in blockers if b is not node)


@dataclass(frozen=True, slots=True)
class Frontage:
    """A building that sees a road: its setback (gap), the side of the road and where along it."""

    node: Node
    gap: float
    side: int
    along: float
    across: float


def frontage(
    road: Node, buildings: list[Node], reach: float, near: Callable[[Node], list[Node]]
) -> dict[str, Frontage]:
    """The buildings in reach of ``road`` with nothing in between (outbuildings left out), by id."""
    long_axis, short_axis, _ = principal_axes(road)
    out: dict[str, Frontage] = {}
    for b in buildings:
        if b.area < FRONT_MIN_AREA_M2 or b.id in out:
            continue
        gap = float(shapely.distance(road.geom, b.geom))
        if gap > reach or not unblocked(b, road.geom, [n for n in near(b) if n.area >= BLOCKER_AREA * b.area]):
            continue
        c = np.asarray(b.centroid)
        p = np.asarray(_nearest_point(road.geom, float(c[0]), float(c[1])))
        side = 1 if float(np.dot(c - p, short_axis)) >= 0 else -1
        out[b.id] = Frontage(b, gap, side, float(np.dot(c, long_axis)), float(np.dot(c, short_axis)))
    return out


def in_row(f: Frontage, seen: dict[str, Frontage]) -> bool:
    """Has the building a neighbour beside it along the road, on its side, set back about as far?"""
    for g in seen.values():
        if g.node is f.node or g.side != f.side or abs(g.gap - f.gap) > SETBACK_TOL_M:
            continue
        if abs(g.across - f.across) > SETBACK_TOL_M + 3.0:
            continue
        if abs(g.along - f.along) <= f.node.radius + g.node.radius + ROW_BESIDE_M:
            return True
    return False
