"""``filter_by_relation``: relations to other objects and to named landmarks."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely
import shapely.ops

from services.memory.hsg.colors import family
from services.memory.hsg.nodes import LandmarkNode, Node, ObjectNode
from services.memory.hsg.query.context import Context, Ids, owner_of
from services.memory.hsg.query.evidence import HALF, SIDE_SCALE_M, logistic, side_margin
from services.memory.hsg.query.step import Evidence, Step, step_for
from services.memory.hsg.query.steps_attribute import second_reading
from services.memory.hsg.query.steps_children import near_nodes
from services.memory.hsg.query.steps_front import in_front_of_objects
from services.memory.hsg.rules import (
    ACROSS_ROAD_M,
    FRONT_REACH_M,
    WITH_M,
    crosses_road,
    in_front,
    neighbour_directions,
    on_side,
)
from shared.schemas.query import (
    DIRECTION_RELATIONS,
    FilterByRelation,
    FilterRelation,
    OpMethod,
    OpParams,
    resolve_class,
)
from shared.schemas.vocab import Color, EdgeRelation, ObjectClass

#: "next to" between two objects, one rung wider than ``adjacent_to``: outlines this close.
NEXT_TO_M = 5.0
#: "at the end of X": an outline this close to the end of the road's centre line (about a house
#: plot around a turning head; set from that, not from any world).
END_REACH_M = 25.0


@dataclass(frozen=True)
class Description:
    """A neighbour described by class and colour (None = any)."""

    classes: frozenset[ObjectClass] | None
    colour: Color | None
    colour_level: int = 0  # 0 exact, 1 family, 2 ignored

    def matches(self, node: Node) -> bool:
        if self.classes is not None and node.object_class not in self.classes:
            return False
        if self.colour is None or self.colour_level >= 2:
            return True
        c = node.color
        if c is None:
            return False
        if c is self.colour or second_reading(node, self.colour):
            return True
        return self.colour_level >= 1 and c in family(self.colour)

    def text(self) -> str:
        parts = []
        if self.colour is not None and self.colour_level < 2:
            parts.append(self.colour.value + ("~" if self.colour_level else ""))
        parts.append("/".join(sorted(c.value for c in self.classes)) if self.classes else "node")
        return " ".join(parts)


EDGE_RELATIONS = {r.value: r for r in EdgeRelation}
CONE_COS = math.cos(math.radians(45.0))


@dataclass
class RelationStep(Step):
    relation: FilterRelation
    first: Description
    second: Description
    # 1: directions with their neighbours, adjacent_to → within NEXT_TO_M, other relations → near;
    # 2: adjacent_to → near, between → next to either. For a landmark: 1 is the looser reading.
    widen: int = 0
    landmark: str | None = None
    other_landmark: str | None = None  # "between A and B": the second named landmark
    method = OpMethod.FILTER_BY_RELATION
    backtrackable = True

    def detail(self) -> str:
        if self.other_landmark is not None:
            return f"between {self.landmark!r} and {self.other_landmark!r}"
        if self.landmark is not None and self.relation is FilterRelation.BETWEEN:
            return f"between {self.landmark!r} and {self.first.text()}"
        if self.landmark is not None:
            return f"{self.relation} {self.landmark!r}"
        if self.relation is FilterRelation.BETWEEN:
            return f"between {self.first.text()} and {self.second.text()}"
        return f"{self.relation} {self.first.text()}"

    def run(self, ctx: Context, cur: Ids) -> Ids:
        if self.landmark is not None:
            lms = ctx.landmarks(self.landmark)
            if not lms:
                return []
            if self.other_landmark is not None:
                others = ctx.landmarks(self.other_landmark)
                return [i for i in cur if self._between_landmarks(ctx, ctx.node(i), lms, others)]
            if self.relation is FilterRelation.BETWEEN:  # a landmark and an object of a class
                return [i for i in cur if self._between_landmarks(ctx, ctx.node(i), lms, self._things(ctx, i))]
            return [i for i in cur if any(self._holds_landmark(ctx, ctx.node(i), lm) for lm in lms)]
        if self.relation is FilterRelation.IN_FRONT_OF and self.widen == 0:
            return in_front_of_objects(ctx, cur, self.first.classes, self.first.matches)
        return [i for i in cur if self._holds(ctx, ctx.node(i))]

    def evidence(self, ctx: Context, rejected: Ids) -> dict[str, Evidence]:
        """The ladder's rungs; a compass side of a landmark also by its margin (a logistic of metres)."""
        out = super().evidence(ctx, rejected)
        if self.landmark is None or self.relation not in DIRECTION_RELATIONS:
            return out
        lms = ctx.landmarks(self.landmark)
        direction = self.relation.removesuffix("_of")
        for i in rejected:
            x = ctx.node(i)
            margins = [side_margin(lm, x.centroid, direction) for lm in lms if lm.id != x.id]
            if not margins:
                continue
            m = max(margins)
            w = HALF * logistic(m / SIDE_SCALE_M)
            if w > out[i].weight:
                out[i] = Evidence(w, f"{self.relation} {self.landmark!r} by margin {m:+.1f} m")
        return out

    # --- to other objects ---------------------------------------------------------------------

    def _holds(self, ctx: Context, x: Node) -> bool:
        if self.relation is FilterRelation.BETWEEN:
            return self._between(ctx, x)
        if self.relation is FilterRelation.WITH:
            return self._with(ctx, x)
        if self.relation is FilterRelation.INSIDE:
            holders = ctx.graph.related_to(x.id, EdgeRelation.CONTAINS)
            if any(self.first.matches(ctx.node(y)) for y in holders):
                return True
            return self.widen >= 1 and any(self.first.matches(ctx.node(y)) for y in near_nodes(ctx, x, 0.0))
        if self.relation is FilterRelation.ADJACENT_TO and self.widen == 1:
            return any(self.first.matches(ctx.node(y)) for y in near_nodes(ctx, x, NEXT_TO_M))
        if self.relation is FilterRelation.NEAR or (self.widen >= 1 and self.relation not in DIRECTION_RELATIONS):
            return any(self.first.matches(ctx.node(y)) for y in near_nodes(ctx, x, ctx.rules.near_m))
        rels = [EDGE_RELATIONS[self.relation]]
        if self.widen >= 1:
            rels += list(neighbour_directions(rels[0]))
        return any(self.first.matches(ctx.node(y)) for r in rels for y in ctx.graph.related_to(x.id, r))

    def _with(self, ctx: Context, x: Node) -> bool:
        """A matching object belongs to x (strictly: x is its owner, see :func:`owner_of`; loosely: it
        stands within WITH_M of x) — the car in a house's driveway is that house's, not the neighbour's."""
        reach = x.radius + WITH_M
        for y, _ in ctx.graph.objects_within(x.centroid[0], x.centroid[1], reach):
            if y.id == x.id or not self.first.matches(y):
                continue
            p = shapely.Point(y.centroid)
            d = float(x.geom.distance(p))
            if d > WITH_M:
                continue
            if self.widen >= 1 or owner_of(ctx, y, x.object_class) is x:
                return True
        return False

    def _between(self, ctx: Context, x: Node) -> bool:
        """Two distinct neighbours on opposite sides; strictly, each is x's nearest on its side."""
        r = ctx.rules.between_max_m
        near = [(o, d) for o, d in ctx.graph.objects_within(x.centroid[0], x.centroid[1], r) if o.id != x.id and d > 0]
        a = [o for o, _ in near if self.first.matches(o)]
        b = [o for o, _ in near if self.second.matches(o)]
        if self.widen >= 2:
            return bool(a or b)
        limit = math.cos(math.radians(ctx.rules.between_min_angle_deg)) if self.widen == 0 else 0.0
        x0 = np.asarray(x.centroid)
        for oa in a:
            va = np.asarray(oa.centroid) - x0
            if self.widen == 0 and _nearest_towards(x0, va, near) is not oa:
                continue
            for ob in b:
                if ob.id == oa.id:
                    continue
                vb = np.asarray(ob.centroid) - x0
                cos = float(np.dot(va, vb) / (np.linalg.norm(va) * np.linalg.norm(vb)))
                if cos > limit:
                    continue
                if self.widen == 0 and _nearest_towards(x0, vb, near) is not ob:
                    continue
                return True
        return False

    # --- to a named landmark ------------------------------------------------------------------

    def _things(self, ctx: Context, i: str) -> list[Node]:
        """The objects described by ``first`` that can be the other of a pair with a landmark."""
        x = ctx.node(i)
        reach = ctx.graph.rules.landmark_direction_m * 2.0
        return [o for o in ctx.graph.objects_reaching(x.centroid[0], x.centroid[1], reach) if self.first.matches(o)]

    def _between_landmarks(self, ctx: Context, x: Node, lms: Sequence[Node], others: Sequence[Node]) -> bool:
        """x lies between the two landmarks (or a landmark and an object): their nearest outline
        points lie on opposite sides of it (the angle they make at x at least ``between_min_angle_deg``;
        loosely a right angle), each within ``landmark_direction_m`` (loosely twice that), x in neither."""
        reach = ctx.graph.rules.landmark_direction_m * (2.0 if self.widen >= 1 else 1.0)
        limit = math.cos(math.radians(90.0 if self.widen >= 1 else ctx.rules.between_min_angle_deg))
        c = shapely.Point(x.centroid)
        ends = []
        for group in (lms, others):
            near = [lm for lm in group if lm.id != x.id and not lm.geom.contains(c)]
            if not near:
                return False
            lm = min(near, key=lambda g: float(g.geom.distance(c)))
            if float(lm.geom.distance(c)) > reach:
                return False
            p, _ = shapely.ops.nearest_points(lm.geom, c)
            ends.append(np.array([p.x - c.x, p.y - c.y]))
        na, nb = (float(np.linalg.norm(v)) for v in ends)
        if na < 1e-9 or nb < 1e-9:
            return True  # touching one of them and not inside: at the boundary between the two
        return float(np.dot(ends[0], ends[1])) / (na * nb) <= limit

    def _holds_landmark(self, ctx: Context, x: Node, lm: LandmarkNode) -> bool:
        if x.id == lm.id:
            return False
        rel, loose = self.relation, self.widen >= 1
        gap = float(shapely.distance(lm.geom, x.geom))
        if rel is FilterRelation.INSIDE:
            inside = x.id in ctx.graph.edges.targets(lm.id, EdgeRelation.CONTAINS)
            return inside or (loose and gap <= ctx.rules.landmark_adjacent_m)
        if rel in (FilterRelation.ADJACENT_TO, FilterRelation.NEAR):
            reach = ctx.rules.landmark_adjacent_m if rel is FilterRelation.ADJACENT_TO else ctx.rules.near_m
            return gap <= reach * (2.0 if loose else 1.0)
        if rel is FilterRelation.FRONTS:
            if gap > ctx.rules.landmark_adjacent_m:
                return False
            return loose or ctx.fronts(x, lm)
        if rel in (FilterRelation.IN_FRONT_OF, FilterRelation.BEHIND):
            front = ctx.facade(lm)
            if front is None or loose:
                return gap <= FRONT_REACH_M
            return in_front(lm, x.centroid, front, behind=rel is FilterRelation.BEHIND)
        if rel is FilterRelation.AT_END_OF:
            return self._at_end(ctx, x, lm)
        if rel is FilterRelation.ACROSS_FROM:
            roads = ctx.roads()
            if gap > ACROSS_ROAD_M or (roads is not None and roads.contains(shapely.Point(x.centroid))):
                return False
            return loose or crosses_road(x.geom, lm.geom, roads)
        direction = rel.removesuffix("_of")
        return gap <= ctx.graph.rules.landmark_direction_m and on_side(
            lm, x.centroid, direction, 67.5 if loose else 45.0
        )

    def _at_end(self, ctx: Context, x: Node, lm: LandmarkNode) -> bool:
        """Within END_REACH_M of an end of the road (its dead end when it has one); loosely twice as
        far from either end."""
        ends = ctx.road_ends(lm, dead_ends=self.widen < 1)
        reach = END_REACH_M * (2.0 if self.widen >= 1 else 1.0)
        return any(float(x.geom.distance(shapely.Point(p))) <= reach for p in ends)

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if self.landmark is not None:
            yield f"{self.relation} {self.landmark!r} → the looser reading", replace(self, widen=1)
            return
        step = self
        # The geometry loosens before a neighbour's colour does: "next to a white van" a little further
        # away, "between a red and a white car" with a third car in the way, are still those cars.
        if self.relation is FilterRelation.ADJACENT_TO:
            step = replace(step, widen=1)
            yield f"adjacent_to → within {NEXT_TO_M:g} m", step
        elif self.relation is FilterRelation.BETWEEN:
            step = replace(step, widen=1)
            yield "between → any neighbours on two sides", step
        elif self.relation is FilterRelation.IN_FRONT_OF:
            step = replace(step, widen=1)
            yield "in_front_of → near", step
        coloured = [d for d in (self.first, self.second) if d.colour is not None]
        if coloured:
            step = replace(step, first=replace(step.first, colour_level=1), second=replace(step.second, colour_level=1))
            yield "neighbour colours → their families", step
            step = replace(step, first=replace(step.first, colour_level=2), second=replace(step.second, colour_level=2))
            yield "neighbour colours dropped", step
        if self.relation is FilterRelation.BETWEEN:
            step = replace(step, widen=2)
            yield "between → next to either", step
        elif self.relation is FilterRelation.ADJACENT_TO:
            step = replace(step, widen=2)
            yield "adjacent_to → near", step
        elif self.relation in (FilterRelation.WITH, FilterRelation.INSIDE):
            step = replace(step, widen=1)
            yield f"{self.relation} → nearby", step
        elif self.relation not in (FilterRelation.NEAR, FilterRelation.IN_FRONT_OF):
            step = replace(step, widen=1)
            what = "with the neighbouring directions" if self.relation in DIRECTION_RELATIONS else "near"
            yield f"{self.relation} → {what}", step


def _nearest_towards(x0: np.ndarray, v: np.ndarray, near: list[tuple[ObjectNode, float]]) -> ObjectNode | None:
    """The nearest neighbour within 45° of direction ``v``."""
    nv = float(np.linalg.norm(v))
    best: tuple[float, int, ObjectNode] | None = None
    for o, d in near:
        w = np.asarray(o.centroid) - x0
        if float(np.dot(w, v)) / (nv * d) >= CONE_COS and (best is None or (d, o.seq) < best[:2]):
            best = (d, o.seq, o)
    return None if best is None else best[2]


@step_for(FilterByRelation)
def _relation(p: OpParams) -> Step:
    assert isinstance(p, FilterByRelation)
    first = Description(frozenset(resolve_class(p.object_class)) if p.object_class else None, p.color)
    other_cls = p.other_class or p.object_class
    second = Description(
        frozenset(resolve_class(other_cls)) if other_cls else None,
        p.other_color if p.other_color is not None else (p.color if p.other_class is None else None),
    )
    return RelationStep(p.relation, first, second, landmark=p.landmark, other_landmark=p.other_landmark)
