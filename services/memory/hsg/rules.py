"""Rule edges: the relations the HSG derives from geometry (paper eq. 4 and the appendix vocabulary).

Every rule is a pure function of the two nodes' current geometry, so the edge set is a function of
the node states: an incremental update and a rebuild from a snapshot give the same graph.

Reading of an edge ``u —R→ v``: v is in R(u) — ``contains(u)`` is what u contains, ``north_of(u)`` is
what lies north of u, ``adjacent_to(u)`` what lies beside u, ``near_corner(u)`` what is near one of
u's corners, ``part_of(u)`` what u is part of. So ``get_child_nodes(relation_type=R)`` on u returns
R(u), and "x is R of y" holds when there is an edge y —R→ x.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import NDArray

from services.memory.hsg.nodes import VEHICLE_CLASSES, LandmarkNode, ObjectNode
from shared.geometry import COMPASS_8, compass8
from shared.schemas.vocab import EdgeRelation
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
      [``across_min_m``, ``across_max_m``], across ≤ ``across_lateral_m``), not in one row.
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
    edges: list[tuple[str, str, EdgeRelation]] = []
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
