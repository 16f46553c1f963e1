"""``select_ordinal``: counts from a side, rows of a lot, counts from a landmark along a road (on
both sides of it, or on the hand of someone travelling along it from the landmark), and counts along
a road from its end or its corners."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace

import numpy as np
import shapely

from services.memory.hsg.names import RELAXED_CUTOFF, is_uav, match_landmarks
from services.memory.hsg.nodes import LandmarkNode, Node, ObjectNode
from services.memory.hsg.query.context import Context, Ids, same_place
from services.memory.hsg.query.step import Step, step_for
from services.memory.hsg.row_count import RowMember, count_row
from services.memory.hsg.rules import (
    principal_axes,
)
from services.memory.hsg.spine import junction_span, place, spine
from shared.schemas.memory import Layer
from shared.schemas.query import (
    ROAD_SIDES,
    OpMethod,
    OpParams,
    SelectOrdinal,
)
from shared.schemas.vocab import LandmarkCategory, ObjectClass

#: Rows of parked vehicles are told apart when their centroids are this far apart across the row.
ROW_GAP_M = 2.5
#: A row of a count from a corner starts at most this much farther from it than the nearest row.
ROW_START_SLACK_M = 40.0

#: A row as counted: each member that counts with its 1-based position from the corner.
Counted = list[tuple[int, RowMember]]


ABSOLUTE_SIDES: dict[str, tuple[float, float]] = {
    "north": (0.0, 1.0),
    "top": (0.0, 1.0),
    "south": (0.0, -1.0),
    "bottom": (0.0, -1.0),
    "east": (1.0, 0.0),
    "right": (1.0, 0.0),
    "west": (-1.0, 0.0),
    "left": (-1.0, 0.0),
}


@dataclass
class OrdinalStep(Step):
    params: SelectOrdinal
    clamp: bool = False
    spread: int = 0  # relaxed: also the positions this many either side
    method = OpMethod.SELECT_ORDINAL

    def detail(self) -> str:
        p = self.params
        if p.from_landmark is not None:
            text = f"{p.position} from {p.from_landmark!r}" + (f" along {p.along!r}" if p.along else "")
            text += f" on the {p.travel_side}" if p.travel_side else ""
        elif p.from_side in ROAD_SIDES:
            text = f"{p.position} from the {p.from_side} of {p.along!r}"
        else:
            text = f"{p.position} from {p.from_side}" + (" (rows)" if p.unit == "row" else "")
            text += f" seen from {p.viewer}" if p.viewer else ""
        return text

    def run(self, ctx: Context, cur: Ids) -> Ids:
        cur = _one_per_place(ctx, cur)
        if not cur:
            return []
        if self.params.from_landmark is not None:
            return self._from_landmark(ctx, cur)
        if self.params.from_side in ROAD_SIDES:
            return self._along_road(ctx, cur)
        side = self._side(ctx, cur)
        if side is None:
            return []
        if self.params.unit == "row":
            groups, (sx, sy) = _rows(ctx, cur, side)
        elif self.params.position == "middle":  # the middle of a line is the same from either end
            axis = _spread_axis(ctx, cur)
            groups, (sx, sy) = [[i] for i in cur], (float(axis[0]), float(axis[1]))
        else:
            groups, (sx, sy) = [[i] for i in cur], side
        keyed = []
        for members in groups:
            proj = sum(ctx.node(m).centroid[0] * sx + ctx.node(m).centroid[1] * sy for m in members) / len(members)
            keyed.append((-proj, min(ctx.node(m).order_key for m in members), members))
        keyed.sort()
        picks = self._pick(len(keyed))
        return ctx.ordered([m for k in picks for m in keyed[k][2]])

    def _from_landmark(self, ctx: Context, cur: Ids) -> Ids:
        """The position-th by distance from the landmark, on each side of it (and of ``along``)."""
        p = self.params
        assert p.from_landmark is not None
        lms = ctx.landmarks(p.from_landmark)
        if not lms:
            return []
        ref = shapely.union_all([lm.geom for lm in lms])
        line = ctx.landmarks(p.along) if p.along else []
        if p.travel_side is not None:
            return self._on_hand(ctx, cur, ref, line[0]) if line else []
        axis = _axis_of(line[0]) if line else _spread_axis(ctx, cur)
        normal = np.array([-axis[1], axis[0]])
        mid = np.asarray(line[0].centroid) if line else None
        groups: dict[tuple[int, int], list[RowMember]] = {}
        for i in cur:
            n = ctx.node(i)
            c = np.asarray(n.centroid)
            (_, _), (px, py) = shapely.get_coordinates(shapely.shortest_line(n.geom.centroid, ref.boundary))
            side_of_ref = 1 if float(np.dot(c - np.array([px, py]), axis)) >= 0 else -1
            across = None if mid is None else float(np.dot(c - mid, normal))
            side_of_line = 0 if across is None else (1 if across >= 0 else -1)
            d = float(ref.distance(shapely.Point(n.centroid)))
            proj = n.outline @ axis
            length = float(proj.max() - proj.min()) if len(proj) else 0.0
            member = RowMember(i, d, across, n.area, length, n.order_key)
            groups.setdefault((side_of_ref, side_of_line), []).append(member)
        rows = [_counted(ctx, members) for members in groups.values()]
        return ctx.ordered([m.id for counted in rows_at_the_corner(rows) for m in self._pick_counted(counted)])

    def _on_hand(self, ctx: Context, cur: Ids, ref: shapely.Geometry, road: LandmarkNode) -> Ids:
        """The count on the traveller's hand: along ``road`` from its junction with ``ref``, away from it.

        The direction of travel at a candidate is the road's centre line where the candidate's foot
        is, pointing away from the junction (either way from a crossing: a count is made on each
        side of it); left is 90° anticlockwise of it. Positions count from where the centre line
        leaves ``ref`` (the corner), along the line, so a curved road is counted as it is driven.
        """
        line = spine(road.geom)
        lo, hi = junction_span(line, ref)
        groups: dict[int, list[RowMember]] = {}
        for i in cur:
            n = ctx.node(i)
            at = place(line, n.centroid)
            ahead = 1 if at.s >= hi or (at.s > lo and at.s - lo >= hi - at.s) else -1
            hand = at.offset * ahead  # > 0: on the left going away from the junction
            if (hand > 0) != (self.params.travel_side == "left") or hand == 0:
                continue
            along = max(at.s - hi, 0.0) if ahead > 0 else max(lo - at.s, 0.0)
            axis = np.asarray(at.tangent)
            proj = n.outline @ axis
            length = float(proj.max() - proj.min()) if len(proj) else 0.0
            groups.setdefault(ahead, []).append(RowMember(i, along, abs(at.offset), n.area, length, n.order_key))
        return ctx.ordered([m.id for g in groups.values() for m in self._pick_counted(_counted(ctx, g))])

    def _along_road(self, ctx: Context, cur: Ids) -> Ids:
        """The count along ``along`` from its end or its corners, on each side of it apart.

        Why not by distance from a landmark: "the last house on X" and "the first building at the
        corner of X" name no landmark where the count starts, only a place on X. The origins are
        stretches of X's centre line: its dead ends (both ends when it has none), or where another
        road meets it. A candidate counts from the origin nearest it along the line, away from it
        (into the road from an end; either way from a crossing), its foot's arc length from the
        origin as its place in the row; a house past the end, facing it head-on, stands at 0 on
        both sides (it closes both rows).
        Positions are counted as from a corner landmark (:func:`count_row`).
        """
        p = self.params
        assert p.along is not None
        named = ctx.landmarks(p.along)
        roads = [lm for lm in named if lm.category is LandmarkCategory.ROAD] or named
        if not roads:
            return []
        road = roads[0]
        line = spine(road.geom)
        if line.is_empty:
            return []
        total = float(line.length)
        half_width = float(road.geom.area) / max(float(road.geom.length), 1e-9)
        if p.from_side == "end":
            feet = (float(line.project(shapely.Point(e))) for e in ctx.road_ends(road, dead_ends=True))
            spans = [(s, s) for s in feet]
        else:
            spans = ctx.road_junctions(road)
        groups: dict[tuple[int, int, int], list[RowMember]] = {}
        for i in cur:
            n = ctx.node(i)
            at = place(line, n.centroid)
            k, (lo, hi) = min(enumerate(spans), key=lambda e: (_gap(at.s, e[1]), e[0]))
            if lo <= 1e-6 or hi >= total - 1e-6:  # an end of the line: the count runs into the road
                ahead = 1 if lo <= 1e-6 else -1
            else:
                ahead = 1 if at.s >= hi or (at.s > lo and at.s - lo >= hi - at.s) else -1
            along = max(at.s - hi, 0.0) if ahead > 0 else max(lo - at.s, 0.0)
            proj = n.outline @ np.asarray(at.tangent)
            length = float(proj.max() - proj.min()) if len(proj) else 0.0
            across = float(line.distance(shapely.Point(n.centroid)))
            member = RowMember(i, along, across, n.area, length, n.order_key)
            past_end = (at.s <= 1e-6 or at.s >= total - 1e-6) and abs(at.offset) <= half_width
            for side in (1, -1) if past_end else (1 if at.offset >= 0 else -1,):
                groups.setdefault((k, ahead, side), []).append(member)
        rows = [_counted(ctx, members, lead=p.from_side == "corner") for members in groups.values()]
        return ctx.ordered([m.id for counted in rows_at_the_corner(rows) for m in self._pick_counted(counted)])

    def _pick_counted(self, counted: list[tuple[int, RowMember]]) -> list[RowMember]:
        """Pick by counted position (a missed house keeps its number); first/last/middle by order."""
        pos = self.params.position
        if not counted:  # every member left out as off the row (two clusters either side of the median)
            return []
        if not isinstance(pos, int):
            return [counted[k][1] for k in self._pick(len(counted))]
        top = counted[-1][0]
        if pos > top:
            return [counted[-1][1]] if self.clamp else []
        return [m for k, m in counted if abs(k - pos) <= self.spread]

    def _pick(self, n: int) -> list[int]:
        pos = self.params.position
        if pos == "first":
            base = [0]
        elif pos == "last":
            base = [n - 1]
        elif pos == "middle":
            base = [(n - 1) // 2] if n % 2 else [n // 2 - 1, n // 2]
        else:
            assert isinstance(pos, int)
            if pos > n:
                return [n - 1] if self.clamp else []
            base = [pos - 1]
        wide = {k + d for k in base for d in range(-self.spread, self.spread + 1)}
        return sorted(k for k in wide if 0 <= k < n)

    def _side(self, ctx: Context, cur: Ids) -> tuple[float, float] | None:
        p = self.params
        if p.from_side == "map_edge":
            return _nearest_map_edge(ctx, cur)
        if p.viewer is None or p.from_side not in ("left", "right"):
            return ABSOLUTE_SIDES[p.from_side]
        cx = float(np.mean([ctx.node(i).centroid[0] for i in cur]))
        cy = float(np.mean([ctx.node(i).centroid[1] for i in cur]))
        eye = viewer_point(ctx, p.viewer, (cx, cy))
        if eye is None:
            return None
        lx, ly = cx - eye[0], cy - eye[1]
        n = math.hypot(lx, ly)
        if n < 1e-9:
            return ABSOLUTE_SIDES[p.from_side]
        left = (-ly / n, lx / n)
        return left if p.from_side == "left" else (-left[0], -left[1])

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if self.params.position != "middle" and self.spread == 0:
            yield f"position {self.params.position} → one either side", replace(self, spread=1)
        if isinstance(self.params.position, int) and not self.clamp:
            yield f"position {self.params.position} → the last one", replace(self, clamp=True, spread=0)


def rows_at_the_corner(rows: Iterable[Counted]) -> list[Counted]:
    """The rows a count from a corner runs along: those starting near it.

    A count is made on each side of the corner and of the road; a row whose first member stands
    ROW_START_SLACK_M farther from the corner than the nearest row's first does not start there (a
    park or a car park fills that corner), and "the 2nd house from the corner" is not its second.
    Where a row starts is judged on the members that count in it (:func:`count_row`), so a piece
    the count leaves out (a blob perception merged over the corner, a yard off the row) cannot make
    the corner's real rows look far from it.
    """
    kept = [r for r in rows if r]
    if not kept:
        return []
    nearest = min(_start(r) for r in kept)
    return [r for r in kept if _start(r) <= nearest + ROW_START_SLACK_M]


def _start(row: Counted) -> float:
    return min(m.along for _, m in row)


def _counted(ctx: Context, members: list[RowMember], *, lead: bool = True) -> Counted:
    plots = all(ctx.node(m.id).object_class is ObjectClass.BUILDING for m in members)
    return count_row(members, plots=plots, lead=lead)


def _gap(s: float, span: tuple[float, float]) -> float:
    """How far arc length ``s`` is from a stretch of the line (0 inside it)."""
    return max(span[0] - s, s - span[1], 0.0)


def _nearest_map_edge(ctx: Context, cur: Ids) -> tuple[float, float]:
    """The outward direction of the map edge nearest the candidates' mean (a count from the edge
    of the map runs inwards from it)."""
    b = ctx.graph.priors.bounds
    cx = float(np.mean([ctx.node(i).centroid[0] for i in cur]))
    cy = float(np.mean([ctx.node(i).centroid[1] for i in cur]))
    gaps = {"east": b.x_max - cx, "west": cx - b.x_min, "north": b.y_max - cy, "south": cy - b.y_min}
    return ABSOLUTE_SIDES[min(gaps, key=lambda k: gaps[k])]


def _one_per_place(ctx: Context, cur: Ids) -> Ids:
    """Count a landmark and the object seen where it stands once (the object)."""
    objs = [ctx.node(i) for i in cur if ctx.graph.node(i).layer is Layer.OBJECT]
    out: Ids = []
    for i in cur:
        n = ctx.node(i)
        if isinstance(n, LandmarkNode) and any(same_place(o, n) for o in objs):
            continue
        out.append(i)
    return out


def _axis_of(node: Node) -> np.ndarray:
    """Unit long axis of a node (a road's direction), pointing east (or north when vertical)."""
    axis, _, _ = principal_axes(node)
    if axis[0] < -1e-9 or (abs(axis[0]) <= 1e-9 and axis[1] < 0):
        axis = -axis
    return axis


def _spread_axis(ctx: Context, cur: Ids) -> np.ndarray:
    pts = np.array([ctx.node(i).centroid for i in cur], dtype=np.float64)
    if len(pts) < 2:
        return np.array([1.0, 0.0])
    _, _, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
    axis = vt[0]
    if axis[0] < -1e-9 or (abs(axis[0]) <= 1e-9 and axis[1] < 0):
        axis = -axis
    return np.asarray(axis, dtype=np.float64)


def _rows(ctx: Context, cur: Ids, side: tuple[float, float]) -> tuple[list[Ids], tuple[float, float]]:
    """Rows of parked vehicles and the direction they are counted along (towards ``side``).

    A lot's vehicles stand side by side, perpendicular to their row, so the rows are told apart
    along the vehicles' mean heading: split where centroids are ROW_GAP_M apart along it. The count
    runs along that axis from the end ``side`` names (a side across the rows — "the 2nd row from the
    left" of rows running west–east — counts from the north end). Without vehicles the rows are
    lines across ``side``.
    """
    nodes = [ctx.node(i) for i in cur]
    heads = [n.heading for n in nodes if isinstance(n, ObjectNode) and n.length > 0]
    if heads:
        theta = 0.5 * math.atan2(sum(math.sin(2 * h) for h in heads), sum(math.cos(2 * h) for h in heads))
        axis = (math.cos(theta), math.sin(theta))
        dot = axis[0] * side[0] + axis[1] * side[1]
        if dot < -0.3 or (abs(dot) <= 0.3 and (axis[1] < -1e-9 or (abs(axis[1]) <= 1e-9 and axis[0] < 0))):
            axis = (-axis[0], -axis[1])
    else:
        axis = side
    proj = sorted((n.centroid[0] * axis[0] + n.centroid[1] * axis[1], n.order_key, n.id) for n in nodes)
    rows: list[Ids] = [[proj[0][2]]]
    for (a, _, _), (b, _, nid) in itertools.pairwise(proj):
        if b - a > ROW_GAP_M:
            rows.append([])
        rows[-1].append(nid)
    return rows, axis


def viewer_point(ctx: Context, viewer: str, towards: tuple[float, float]) -> tuple[float, float] | None:
    """Where a viewer stands: the UAV, or the point of the named landmark nearest to ``towards``."""
    if is_uav(viewer):
        return None if ctx.uav is None else (ctx.uav.x, ctx.uav.y)
    lms = match_landmarks(viewer, ctx.graph.landmark_nodes(), RELAXED_CUTOFF)
    if not lms:
        return None
    target = shapely.Point(towards)
    lm = min(lms, key=lambda m: (float(m.geom.distance(target)), m.seq))
    (x, y), _ = shapely.get_coordinates(shapely.shortest_line(lm.geom.exterior, target))
    return float(x), float(y)


@step_for(SelectOrdinal)
def _ordinal(p: OpParams) -> Step:
    assert isinstance(p, SelectOrdinal)
    return OrdinalStep(p)
