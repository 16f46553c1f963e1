"""``get_child_nodes``: nodes related to the current ones by an edge (or by nearness, relaxed)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import shapely

from services.memory.hsg.nodes import LandmarkNode, Node
from services.memory.hsg.query.context import Context, Ids, graph_cache
from services.memory.hsg.query.step import Step, step_for
from services.memory.hsg.rules import (
    ACROSS_ROAD_M,
    DIRECTIONS,
    crosses_road,
    neighbour_directions,
)
from shared.schemas.query import (
    GetChildNodes,
    OpMethod,
    OpParams,
)
from shared.schemas.vocab import EdgeRelation

TOPOLOGICAL = (EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO, EdgeRelation.NEAR_CORNER)
KIN: dict[EdgeRelation, tuple[EdgeRelation, ...]] = {
    EdgeRelation.CONTAINS: (EdgeRelation.ADJACENT_TO,),
    EdgeRelation.ADJACENT_TO: (EdgeRelation.NEAR_CORNER, EdgeRelation.CONTAINS),
    EdgeRelation.NEAR_CORNER: (EdgeRelation.ADJACENT_TO,),
    EdgeRelation.SAME_ROW: (EdgeRelation.ADJACENT_TO,),
    EdgeRelation.ACROSS_FROM: (EdgeRelation.ADJACENT_TO,),
}


@dataclass
class ChildStep(Step):
    relations: tuple[EdgeRelation, ...]
    near: bool = False  # also every node within near_m (geometric)
    include_self: bool = False
    method = OpMethod.GET_CHILD_NODES

    def detail(self) -> str:
        rels = ",".join(r.value for r in self.relations)
        return f"relation_type={rels}" + ("+near" if self.near else "") + (" and self" if self.include_self else "")

    def run(self, ctx: Context, cur: Ids) -> Ids:
        out = ctx.graph.children(cur, self.relations)
        if self.include_self:
            out |= set(cur)
        if EdgeRelation.ACROSS_FROM in self.relations:  # from a landmark: across the road from it
            for u in cur:
                n = ctx.node(u)
                if isinstance(n, LandmarkNode):
                    out |= across_road(ctx, n)
        if self.near:
            for u in cur:
                out |= near_nodes(ctx, ctx.node(u), ctx.rules.near_m)
        return ctx.ordered(out)

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        rungs: list[tuple[tuple[EdgeRelation, ...], bool]] = []
        kin = list(self.relations)
        for r in self.relations:
            extra: tuple[EdgeRelation, ...] = KIN.get(r, ())
            if r in DIRECTIONS:
                extra = neighbour_directions(r)
            kin += [e for e in extra if e not in kin]
        rungs.append((tuple(kin), False))
        wide = kin + [r for r in TOPOLOGICAL if r not in kin]
        rungs.append((tuple(wide), False))
        rungs.append((tuple(wide), True))
        last: tuple[tuple[EdgeRelation, ...], bool] = (self.relations, self.near)
        for rels, near in rungs:
            if (set(rels), near) == (set(last[0]), last[1]):
                continue
            step = ChildStep(rels, near, self.include_self)
            yield f"{self.detail().split('=', 1)[1]} → {step.detail().split('=', 1)[1]}", step
            last = (rels, near)


@step_for(GetChildNodes)
def _children(p: OpParams) -> Step:
    assert isinstance(p, GetChildNodes)
    return ChildStep(tuple(p.relation_type), include_self=p.include_self)


def near_nodes(ctx: Context, node: Node, r: float) -> frozenset[str]:
    """Objects and landmarks within ``r`` metres of a node's outline (excluding the node); cached for
    the graph's version (a relation's relaxed readings ask for the same node's neighbours again)."""
    cache = graph_cache(ctx.graph, ctx.rules).near
    key = (node.id, r)
    hit = cache.get(key)
    if hit is not None:
        return hit
    g = ctx.graph
    cands = [o for o in g.objects_reaching(node.centroid[0], node.centroid[1], node.radius + r) if o.id != node.id]
    out: set[str] = set()
    if cands:
        geoms = np.array([o.geom for o in cands], dtype=object)
        d = shapely.distance(node.geom, geoms)
        out |= {o.id for o, di in zip(cands, d.tolist(), strict=True) if di <= r}
    out |= {lm.id for lm in g.landmarks_within(node.geom, r) if lm.id != node.id}
    cache[key] = frozen = frozenset(out)
    return frozen


def across_road(ctx: Context, lm: Node) -> set[str]:
    """Objects across a road from a landmark: within ACROSS_ROAD_M, a road in between, not on one.

    The object→object ``across_from`` edges are cars facing each other over a lot aisle; from a
    landmark the relation people mean is "across the street", which needs the roads of the map.
    """
    roads = ctx.roads()
    if roads is None:
        return set()
    reach = lm.radius + ACROSS_ROAD_M + ctx.graph.max_object_radius
    out: set[str] = set()
    for o, _ in ctx.graph.objects_within(lm.centroid[0], lm.centroid[1], reach):
        if o.id == lm.id or float(shapely.distance(lm.geom, o.geom)) > ACROSS_ROAD_M:
            continue
        if roads.contains(shapely.Point(o.centroid)):
            continue
        if crosses_road(o.geom, lm.geom, roads):
            out.add(o.id)
    return out
