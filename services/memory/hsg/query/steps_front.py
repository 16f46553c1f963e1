"""In front of an object: ``filter_by_relation(relation='in_front_of', object_class=…)`` with no landmark.

"The car in front of the white house" names no landmark, yet the house has a front all the same:
the facade that faces its nearest road (:func:`~services.memory.hsg.rules.facing`, the reading a
named landmark gets). X is in front of the house when it lies between that facade and the road:
beyond the facade, no further out than the road's centre line, and not far past the facade's ends;
of a row of houses, it is in front of the one it stands most squarely before.

The reach is the house's own front plot, measured, not a constant: the gap from its outline to the
road (the front garden or drive, a few metres in a terrace, fifteen or more in a suburb) plus half
the road's width (a car at the kerb on the house's side is still in front of it; past the centre
line it stands across the road). It is capped at ``FRONT_REACH_M``, the reach of a named landmark's
front, so a house set far back from its road does not claim the whole block. A house with no road
near enough to say which way it faces gets a front garden's depth (:data:`FRONT_YARD_M`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from services.memory.hsg.nodes import Node
from services.memory.hsg.query.context import Context, Ids
from services.memory.hsg.rules import FRONT_LATERAL_M, FRONT_REACH_M, facing, frontness
from shared.schemas.vocab import LandmarkCategory, ObjectClass

#: The front of a building that faces no road within ``FRONT_REACH_M``: a front garden's depth
#: (five to ten metres in a British street) and a little more.
FRONT_YARD_M = 12.0


@dataclass(frozen=True, slots=True)
class Front:
    """Which way an object faces (unit normal of its facade) and how far out its front reaches."""

    normal: NDArray[np.float64]
    reach: float


def road_width(geom: shapely.Geometry) -> float:
    """A road polygon's width: twice its area over its perimeter (a long strip's perimeter is twice its length)."""
    return 2.0 * float(geom.area) / max(float(geom.length), 1e-9)


def object_front(ctx: Context, y: Node) -> Front | None:
    """The front of ``y``: its facade facing its nearest road, reaching to that road's centre line
    (at most ``FRONT_REACH_M``); None when the map has no roads to face."""
    normal = facing(y, ctx.roads())
    if normal is None:
        return None
    roads = [lm for lm in ctx.graph.landmarks_within(y.geom, FRONT_REACH_M) if lm.category is LandmarkCategory.ROAD]
    if not roads:
        return Front(normal, FRONT_YARD_M)
    road = min(roads, key=lambda r: float(shapely.distance(y.geom, r.geom)))
    gap = float(shapely.distance(y.geom, road.geom))
    return Front(normal, min(gap + road_width(road.geom) / 2.0, FRONT_REACH_M))


def in_front_of_objects(
    ctx: Context, cur: Ids, classes: frozenset[ObjectClass] | None, matches: Callable[[Node], bool]
) -> Ids:
    """The candidates whose front object (see :func:`front_object`) ``matches`` accepts."""
    fronts: dict[str, Front | None] = {}  # each house is asked by every candidate near it
    kept: Ids = []
    for i in cur:
        y = front_object(ctx, ctx.node(i), classes, fronts)
        if y is not None and matches(y):
            kept.append(i)
    return kept


def front_object(
    ctx: Context, x: Node, classes: frozenset[ObjectClass] | None, fronts: dict[str, Front | None]
) -> Node | None:
    """The object of ``classes`` that ``x`` stands most squarely in front of (its centroid least far
    past the facade's ends; ties: the nearer facade). In a row of houses a car in front of one is
    not in front of its neighbour too, though it lies within a few metres of that facade's end."""
    best: tuple[float, float, int, Node] | None = None
    for y in ctx.graph.objects_reaching(x.centroid[0], x.centroid[1], FRONT_REACH_M):
        if y.id == x.id or (classes is not None and y.object_class not in classes):
            continue
        if y.id not in fronts:
            fronts[y.id] = object_front(ctx, y)
        front = fronts[y.id]
        if front is None:
            continue
        along, lateral, depth, width = frontness(y, x.centroid, front.normal)
        past_end = abs(lateral) - width
        if depth < along <= depth + front.reach and past_end <= FRONT_LATERAL_M:
            key = (past_end, along - depth, y.seq, y)
            if best is None or key[:3] < best[:3]:
                best = key
    return None if best is None else best[3]
