"""The operation-chain executor with the paper's relaxation (Algorithm 2) and a readable trace.

A chain from :mod:`shared.schemas.query` is bound to typed parameter models (``bind_chain``); each
bound operation becomes a :class:`Step` through a registry keyed by the parameter model's type, so
no method name is ever looked up with ``getattr``.

Execution starts from every landmark and object node. When a step empties the candidate set and
relaxation is on, that constraint is relaxed (one *trial* per relaxed step, at most ``max_trials``):

1. for a check right after an ordinal ("the 6th house from the corner … with a brown roof"), the
   count is widened first (position k → k ± 1) and the check re-run: people miscount more often
   than they misname a colour;
2. the step's own ladder, most specific first — a relation widens to its kin and then to
   geometric nearness (``adjacent_to → +near_corner,contains → … → near``), a colour widens to its
   family, then to unknown colours, a name lowers its fuzzy cut-off, an ordinal is widened by one
   position and then clamped;
3. for a filter, the nearest upstream ``get_child_nodes`` is widened instead and the steps in between
   re-run (a white car just outside the road polygon beats any car inside it);
4. the step is dropped (the candidates before it are kept — the paper's "fallback: 1 node", which may
   end on the landmark itself). The target class is never dropped for another: a class filter that
   finds nothing keeps only the landmarks among its input, so the answer is the anchor itself.

Steps that relate candidates to a *named landmark* (the front row of a road, across the road from a
building, in front of it, on a side of it, the junction of two roads, a count from a corner) use the
predicates at the end of :mod:`services.memory.hsg.rules`; what they derive per road is cached for
the graph's version.

The answer is the candidate with the highest confidence (objects before landmarks, and a
landmark's own sighting last — a description names a landmark by its name; ties by sightings,
recency, then creation order); an empty result is ``found=False`` with the reason.
"""

from __future__ import annotations

import itertools
import math
import weakref
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np
import shapely

from services.memory.hsg.colors import family
from services.memory.hsg.graph import BLOCK_ID, SceneGraph
from services.memory.hsg.names import RELAXED_CUTOFF, STRICT_CUTOFF, is_uav, match_landmarks
from services.memory.hsg.nodes import LandmarkNode, Node, ObjectNode
from services.memory.hsg.row_count import RowMember, count_row
from services.memory.hsg.rules import (
    ACROSS_ROAD_M,
    DIRECTIONS,
    FRONT_REACH_M,
    WITH_M,
    Frontage,
    crosses_road,
    facing,
    frontage,
    in_front,
    in_row,
    meeting_point,
    neighbour_directions,
    on_side,
    principal_axes,
    unblocked,
)
from shared.geometry import Point2D, distance
from shared.schemas.memory import Layer
from shared.schemas.query import (
    FilterByAttribute,
    FilterByClass,
    FilterByRelation,
    GetChildNodes,
    GetGeonodeByName,
    NearestTo,
    OpParams,
    QueryRequest,
    QueryResult,
    SelectOrdinal,
    TraceStep,
    bind_chain,
    resolve_class,
)
from shared.schemas.vocab import Color, EdgeRelation, LandmarkCategory, ObjectClass
from shared.settings.memory import RelationParams

Ids = list[str]

TOPOLOGICAL = (EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO, EdgeRelation.NEAR_CORNER)
KIN: dict[EdgeRelation, tuple[EdgeRelation, ...]] = {
    EdgeRelation.CONTAINS: (EdgeRelation.ADJACENT_TO,),
    EdgeRelation.ADJACENT_TO: (EdgeRelation.NEAR_CORNER, EdgeRelation.CONTAINS),
    EdgeRelation.NEAR_CORNER: (EdgeRelation.ADJACENT_TO,),
    EdgeRelation.SAME_ROW: (EdgeRelation.ADJACENT_TO,),
    EdgeRelation.ACROSS_FROM: (EdgeRelation.ADJACENT_TO,),
}
CLASS_KIN: dict[ObjectClass, tuple[ObjectClass, ...]] = {
    ObjectClass.CAR: (ObjectClass.VAN_TRUCK,),
    ObjectClass.VAN_TRUCK: (ObjectClass.CAR,),
    ObjectClass.PARKING_LOT: (ObjectClass.GROUND, ObjectClass.ROAD),
    ObjectClass.ROAD: (ObjectClass.PARKING_LOT,),
    ObjectClass.GROUND: (ObjectClass.TREE_VEGETATION, ObjectClass.PARKING_LOT),
    ObjectClass.TREE_VEGETATION: (ObjectClass.GROUND,),
}
SIZE_WORDS = {"large": "large", "big": "large", "huge": "large", "small": "small", "little": "small"}
SIZE_WORDS |= {"compact": "small", "tiny": "small", "medium": "medium", "mid": "medium"}
MAX_CANDIDATES_LISTED = 50


#: "next to" between two objects, one rung wider than ``adjacent_to``: outlines this close.
NEXT_TO_M = 5.0
#: Rows of parked vehicles are told apart when their centroids are this far apart across the row.
ROW_GAP_M = 2.5


@dataclass
class _GraphCache:
    """What the landmark predicates derive from a graph state (kept while its version holds)."""

    version: int
    rules: RelationParams
    radius: dict[ObjectClass, float] = field(default_factory=dict)
    frontages: dict[str, dict[str, Frontage]] = field(default_factory=dict)


_CACHES: weakref.WeakKeyDictionary[SceneGraph, _GraphCache] = weakref.WeakKeyDictionary()


def graph_cache(graph: SceneGraph, rules: RelationParams) -> _GraphCache:
    c = _CACHES.get(graph)
    if c is None or c.version != graph.version or c.rules != rules:
        c = _GraphCache(graph.version, rules)
        _CACHES[graph] = c
    return c


@dataclass
class Context:
    graph: SceneGraph
    rules: RelationParams
    uav: Point2D | None
    _roads: shapely.Geometry | None = None
    _names: dict[str, list[LandmarkNode]] | None = None
    _sightings: dict[str, bool] | None = None

    def node(self, node_id: str) -> Node:
        return self.graph.node(node_id)

    def ordered(self, ids: set[str] | Ids) -> Ids:
        return sorted(set(ids), key=self.graph.rank.__getitem__)

    def roads(self) -> shapely.Geometry | None:
        """The union of the road landmarks (None when the map has none)."""
        if self._roads is None:
            polys = [lm.geom for lm in self.graph.landmark_nodes() if lm.category is LandmarkCategory.ROAD]
            self._roads = shapely.union_all(polys) if polys else shapely.Polygon()
        return None if self._roads.is_empty else self._roads

    def landmarks(self, name: str) -> list[LandmarkNode]:
        """A landmark named in a step's argument: the strict matches, else the relaxed ones."""
        if self._names is None:
            self._names = {}
        if name not in self._names:
            lms = self.graph.landmark_nodes()
            self._names[name] = match_landmarks(name, lms, STRICT_CUTOFF) or match_landmarks(name, lms, RELAXED_CUTOFF)
        return self._names[name]

    def is_sighting(self, node_id: str) -> bool:
        """Is this object node a landmark seen by perception (its outline is the landmark's: IoU ≥ ½)?

        A description names a landmark by its name, so "the brown-roofed house next to X" is not X's
        own sighting, nor another landmark's: such nodes are picked last.
        """
        if self._sightings is None:
            self._sightings = {}
        if node_id not in self._sightings:
            n = self.node(node_id)
            self._sightings[node_id] = isinstance(n, ObjectNode) and any(
                same_place(lm, n) for lm in self.graph.landmarks_within(n.geom, 0.0)
            )
        return self._sightings[node_id]

    def fronts(self, x: Node, lm: LandmarkNode) -> bool:
        """Does x front the landmark: a building of its front row, or a vehicle at such a building (in
        its driveway) — a vehicle at no building fronts it when nothing stands in between."""
        reach = self.rules.landmark_adjacent_m
        if x.object_class is not ObjectClass.BUILDING:
            owner = owner_of(self, x, ObjectClass.BUILDING)
            if owner is None:
                return unblocked(x, lm.geom, self.buildings_near(x.geom, reach))
            x = owner
        mine = self._frontage(lm).get(x.id)
        if mine is None:
            return False
        for road in self.graph.landmarks_within(x.geom, reach):
            if road is lm or road.category is not LandmarkCategory.ROAD:
                continue
            theirs = self._frontage(road).get(x.id)
            if theirs is None:
                continue
            here, there = in_row(mine, self._frontage(lm)), in_row(theirs, self._frontage(road))
            if there and not here:
                return False
            if here == there and theirs.gap > mine.gap:
                return False
        return True

    def _frontage(self, road: LandmarkNode) -> dict[str, Frontage]:
        cache = graph_cache(self.graph, self.rules).frontages
        f = cache.get(road.id)
        if f is None:
            reach = self.rules.landmark_adjacent_m
            near = self.buildings_near(road.geom, reach)
            f = frontage(road, near, reach, lambda b: self.buildings_near(b.geom, reach))
            cache[road.id] = f
        return f

    def frontage_road(self, lm: LandmarkNode) -> shapely.Geometry | None:
        """The road a landmark faces: the nearest one it fronts (its front row), else the nearest road."""
        reach = self.rules.landmark_adjacent_m
        roads = [r for r in self.graph.landmarks_within(lm.geom, reach) if r.category is LandmarkCategory.ROAD]
        roads.sort(key=lambda r: (float(shapely.distance(r.geom, lm.geom)), r.seq))
        front = next((r for r in roads if r is not lm and self.fronts(lm, r)), None)
        if front is not None:
            return front.geom
        return self.roads()

    def max_radius(self, cls: ObjectClass) -> float:
        """The largest radius of an object of this class (search reaches per class: a road seen as
        an object is hundreds of metres long, a house is not)."""
        radius = graph_cache(self.graph, self.rules).radius
        if cls not in radius:
            radius[cls] = max((o.radius for o in self.graph.objects.values() if o.object_class is cls), default=0.0)
        return radius[cls]

    def buildings_near(self, geom: shapely.Geometry, r: float) -> list[Node]:
        """Building objects and landmarks within ``r`` metres of ``geom`` (what can stand in between)."""
        c = geom.centroid
        reach = r + float(shapely.minimum_bounding_radius(geom)) + self.max_radius(ObjectClass.BUILDING)
        near = [o for o, _ in self.graph.objects_within(c.x, c.y, reach) if o.object_class is ObjectClass.BUILDING]
        out: list[Node] = []
        if near:
            gaps = shapely.distance(geom, np.array([o.geom for o in near], dtype=object))
            out = [o for o, d in zip(near, gaps.tolist(), strict=True) if d <= r]
        out += [lm for lm in self.graph.landmarks_within(geom, r) if lm.object_class is ObjectClass.BUILDING]
        return out


class Step(ABC):
    """One bound operation; relaxed variants come from :meth:`ladder`."""

    method = ""
    backtrackable = False  # a filter: widening an upstream get_child_nodes may help it

    @abstractmethod
    def detail(self) -> str: ...

    @abstractmethod
    def run(self, ctx: Context, cur: Ids) -> Ids: ...

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        """Relaxed variants of this step, most specific first (the drop is not one of them)."""
        return iter(())


StepFactory = Callable[[OpParams], Step]
STEPS: dict[type[OpParams], StepFactory] = {}


def step_for(params_type: type[OpParams]) -> Callable[[StepFactory], StepFactory]:
    def deco(factory: StepFactory) -> StepFactory:
        STEPS[params_type] = factory
        return factory

    return deco


# --- get_geonode_by_name -------------------------------------------------------------------


@dataclass
class NameStep(Step):
    name: str
    cutoff: float = STRICT_CUTOFF
    everything: bool = False  # the last rung: every landmark
    method = "get_geonode_by_name"

    def detail(self) -> str:
        return repr(self.name)

    def run(self, ctx: Context, cur: Ids) -> Ids:
        lms = ctx.graph.landmark_nodes()
        if self.everything:
            return [lm.id for lm in lms]
        return [lm.id for lm in match_landmarks(self.name, lms, self.cutoff)]

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        yield f"fuzzy name cut-off {self.cutoff:.0f} → {RELAXED_CUTOFF:.0f}", replace(self, cutoff=RELAXED_CUTOFF)
        yield "every landmark", replace(self, everything=True)


@step_for(GetGeonodeByName)
def _name(p: OpParams) -> Step:
    assert isinstance(p, GetGeonodeByName)
    return NameStep(p.name)


# --- get_child_nodes -----------------------------------------------------------------------


@dataclass
class ChildStep(Step):
    relations: tuple[EdgeRelation, ...]
    near: bool = False  # also every node within near_m (geometric)
    include_self: bool = False
    method = "get_child_nodes"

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


def near_nodes(ctx: Context, node: Node, r: float) -> set[str]:
    """Objects and landmarks within ``r`` metres of a node's outline (excluding the node)."""
    g = ctx.graph
    reach = node.radius + r + g.max_object_radius
    cands = [o for o, _ in g.objects_within(node.centroid[0], node.centroid[1], reach) if o.id != node.id]
    out: set[str] = set()
    if cands:
        geoms = np.array([o.geom for o in cands], dtype=object)
        d = shapely.distance(node.geom, geoms)
        out |= {o.id for o, di in zip(cands, d.tolist(), strict=True) if di <= r}
    out |= {lm.id for lm in g.landmarks_within(node.geom, r) if lm.id != node.id}
    return out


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


# --- filter_by_class -----------------------------------------------------------------------


@dataclass
class ClassStep(Step):
    label: str
    classes: frozenset[ObjectClass]
    method = "filter_by_class"
    backtrackable = True

    def detail(self) -> str:
        return self.label

    def run(self, ctx: Context, cur: Ids) -> Ids:
        return [i for i in cur if ctx.node(i).object_class in self.classes]

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        wider = set(self.classes)
        for c in self.classes:
            wider |= set(CLASS_KIN.get(c, ()))
        if wider != self.classes:
            names = ",".join(sorted(c.value for c in wider))
            yield f"{self.label} → {names}", ClassStep(names, frozenset(wider))


@step_for(FilterByClass)
def _class(p: OpParams) -> Step:
    assert isinstance(p, FilterByClass)
    return ClassStep(p.object_class, frozenset(resolve_class(p.object_class)))


# --- filter_by_attribute -------------------------------------------------------------------


@dataclass
class AttributeStep(Step):
    key: str
    value: str
    level: int = 0  # colour: 0 exact, 1 family, 2 family or unknown; size: 1 = neighbouring sizes
    method = "filter_by_attribute"
    backtrackable = True

    def detail(self) -> str:
        return f"{self.key}={self.value}"

    def run(self, ctx: Context, cur: Ids) -> Ids:
        if self.key == "color":
            return [i for i in cur if self._colour_ok(ctx.node(i))]
        if self.key == "size":
            return self._by_size(ctx, cur)
        want = self.value.strip().lower()
        out = []
        for i in cur:
            attrs = ctx.node(i).attributes()
            have = attrs.get(self.key, "") or (attrs.get("phrase", "") if self.key == "kind" else "")
            if want and want in have.lower():
                out.append(i)
        return out

    def _colour_ok(self, node: Node) -> bool:
        want, c = Color(self.value), node.color
        if c is None:  # only an object can be of a colour nobody read
            return self.level >= 2 and isinstance(node, ObjectNode)
        return c is want or _second_reading(node, want) or (self.level >= 1 and c in family(want))

    def _by_size(self, ctx: Context, cur: Ids) -> Ids:
        word = SIZE_WORDS.get(self.value.strip().lower())
        if word is None:
            return []
        ok = {"small": {"small"}, "medium": {"medium"}, "large": {"large"}}[word]
        if self.level >= 1:
            ok |= {"medium"}
        return [i for i in cur if size_class(ctx, ctx.node(i)) in ok]

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if self.key == "color":
            yield f"colour {self.value} → its family", replace(self, level=1)
            yield f"colour {self.value} → family or unknown", replace(self, level=2)
        elif self.key == "size":
            yield f"size {self.value} → or medium", replace(self, level=1)


#: A colour that got this share of an object's colour votes is one of its colours, not only the
#: majority: a gray car read as silver in 6 of 10 frames is still "the gray car" people see.
SECOND_READING_SHARE = 0.35


def _second_reading(node: Node, want: Color) -> bool:
    if not isinstance(node, ObjectNode) or not node.color_votes:
        return False
    total = sum(node.color_votes.values())
    return total > 0 and node.color_votes.get(want.value, 0.0) >= SECOND_READING_SHARE * total


def size_class(ctx: Context, node: Node) -> str:
    """small / medium / large by area tercile among the objects of the node's class."""
    areas = sorted(o.area for o in ctx.graph.objects.values() if o.object_class is node.object_class)
    if len(areas) < 3:
        return "medium"
    lo, hi = areas[len(areas) // 3], areas[(2 * len(areas)) // 3]
    if node.area < lo:
        return "small"
    if node.area > hi:
        return "large"
    return "medium"


@step_for(FilterByAttribute)
def _attribute(p: OpParams) -> Step:
    assert isinstance(p, FilterByAttribute)
    return AttributeStep(p.key, p.value)


# --- filter_by_relation --------------------------------------------------------------------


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
        if c is self.colour or _second_reading(node, self.colour):
            return True
        return self.colour_level >= 1 and c in family(self.colour)

    def text(self) -> str:
        parts = []
        if self.colour is not None and self.colour_level < 2:
            parts.append(self.colour.value + ("~" if self.colour_level else ""))
        parts.append("/".join(sorted(c.value for c in self.classes)) if self.classes else "node")
        return " ".join(parts)


EDGE_RELATIONS = {r.value: r for r in EdgeRelation}
_DIRECTION_NAMES = frozenset(r.value for r in DIRECTIONS)
CONE_COS = math.cos(math.radians(45.0))


@dataclass
class RelationStep(Step):
    relation: str
    first: Description
    second: Description
    # 1: directions with their neighbours, adjacent_to → within NEXT_TO_M, other relations → near;
    # 2: adjacent_to → near, between → next to either. For a landmark: 1 is the looser reading.
    widen: int = 0
    landmark: str | None = None
    method = "filter_by_relation"
    backtrackable = True

    def detail(self) -> str:
        if self.landmark is not None:
            return f"{self.relation} {self.landmark!r}"
        if self.relation == "between":
            return f"between {self.first.text()} and {self.second.text()}"
        return f"{self.relation} {self.first.text()}"

    def run(self, ctx: Context, cur: Ids) -> Ids:
        if self.landmark is not None:
            lms = ctx.landmarks(self.landmark)
            if not lms:
                return []
            return [i for i in cur if any(self._holds_landmark(ctx, ctx.node(i), lm) for lm in lms)]
        return [i for i in cur if self._holds(ctx, ctx.node(i))]

    # --- to other objects ---------------------------------------------------------------------

    def _holds(self, ctx: Context, x: Node) -> bool:
        if self.relation == "between":
            return self._between(ctx, x)
        if self.relation == "with":
            return self._with(ctx, x)
        if self.relation == "inside":
            holders = ctx.graph.related_to(x.id, EdgeRelation.CONTAINS)
            if any(self.first.matches(ctx.node(y)) for y in holders):
                return True
            return self.widen >= 1 and any(self.first.matches(ctx.node(y)) for y in near_nodes(ctx, x, 0.0))
        if self.relation == "adjacent_to" and self.widen == 1:
            return any(self.first.matches(ctx.node(y)) for y in near_nodes(ctx, x, NEXT_TO_M))
        if self.relation == "near" or (self.widen >= 1 and self.relation not in _DIRECTION_NAMES):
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

    def _holds_landmark(self, ctx: Context, x: Node, lm: LandmarkNode) -> bool:
        if x.id == lm.id:
            return False
        rel, loose = self.relation, self.widen >= 1
        gap = float(shapely.distance(lm.geom, x.geom))
        if rel == "inside":
            inside = x.id in ctx.graph.edges.targets(lm.id, EdgeRelation.CONTAINS)
            return inside or (loose and gap <= ctx.rules.landmark_adjacent_m)
        if rel in ("adjacent_to", "near"):
            reach = ctx.rules.landmark_adjacent_m if rel == "adjacent_to" else ctx.rules.near_m
            return gap <= reach * (2.0 if loose else 1.0)
        if rel == "fronts":
            if gap > ctx.rules.landmark_adjacent_m:
                return False
            return loose or ctx.fronts(x, lm)
        if rel in ("in_front_of", "behind"):
            front = facing(lm, ctx.frontage_road(lm))
            if front is None or loose:
                return gap <= FRONT_REACH_M
            return in_front(lm, x.centroid, front, behind=rel == "behind")
        if rel == "across_from":
            roads = ctx.roads()
            if gap > ACROSS_ROAD_M or (roads is not None and roads.contains(shapely.Point(x.centroid))):
                return False
            return loose or crosses_road(x.geom, lm.geom, roads)
        direction = rel.removesuffix("_of")
        return gap <= ctx.graph.rules.landmark_direction_m and on_side(
            lm, x.centroid, direction, 67.5 if loose else 45.0
        )

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if self.landmark is not None:
            yield f"{self.relation} {self.landmark!r} → the looser reading", replace(self, widen=1)
            return
        step = self
        # The geometry loosens before a neighbour's colour does: "next to a white van" a little further
        # away, "between a red and a white car" with a third car in the way, are still those cars.
        if self.relation == "adjacent_to":
            step = replace(step, widen=1)
            yield f"adjacent_to → within {NEXT_TO_M:g} m", step
        elif self.relation == "between":
            step = replace(step, widen=1)
            yield "between → any neighbours on two sides", step
        coloured = [d for d in (self.first, self.second) if d.colour is not None]
        if coloured:
            step = replace(step, first=replace(step.first, colour_level=1), second=replace(step.second, colour_level=1))
            yield "neighbour colours → their families", step
            step = replace(step, first=replace(step.first, colour_level=2), second=replace(step.second, colour_level=2))
            yield "neighbour colours dropped", step
        if self.relation == "between":
            step = replace(step, widen=2)
            yield "between → next to either", step
        elif self.relation == "adjacent_to":
            step = replace(step, widen=2)
            yield "adjacent_to → near", step
        elif self.relation in ("with", "inside"):
            step = replace(step, widen=1)
            yield f"{self.relation} → nearby", step
        elif self.relation != "near":
            step = replace(step, widen=1)
            what = "with the neighbouring directions" if self.relation in _DIRECTION_NAMES else "near"
            yield f"{self.relation} → {what}", step


def owner_of(ctx: Context, y: Node, cls: ObjectClass) -> Node | None:
    """The node of class ``cls`` a vehicle belongs to: the first one straight ahead of or behind it
    along its heading within WITH_M (a driveway leads to its house), else the nearest within WITH_M."""
    if isinstance(y, ObjectNode) and y.length > 0:
        ux, uy = math.cos(y.heading), math.sin(y.heading)
        reach = WITH_M + y.length / 2
        x0, y0 = y.centroid
        ray = shapely.LineString([(x0 - ux * reach, y0 - uy * reach), (x0 + ux * reach, y0 + uy * reach)])
        cands: list[Node] = [o for o, _ in ctx.graph.objects_within(x0, y0, reach + ctx.max_radius(cls))]
        cands += ctx.graph.landmarks_within(ray, 0.0)
        p = shapely.Point(x0, y0)
        hit = [
            (float(n.geom.distance(p)), n.order_key, n)
            for n in cands
            if n.id != y.id and n.object_class is cls and ray.intersects(n.geom)
        ]
        if hit:
            return min(hit, key=lambda h: h[:2])[2]
    return _nearest_of_class(ctx, y, cls, WITH_M)


def _nearest_of_class(ctx: Context, y: Node, cls: ObjectClass, within: float) -> Node | None:
    """The node of class ``cls`` (object or landmark) whose outline is nearest to y's centroid."""
    p = shapely.Point(y.centroid)
    best: tuple[float, tuple[int, int], Node] | None = None
    reach = within + ctx.max_radius(cls)
    cands: list[Node] = [o for o, _ in ctx.graph.objects_within(y.centroid[0], y.centroid[1], reach)]
    cands += ctx.graph.landmarks_within(p, within)
    for n in cands:
        if n.id == y.id or n.object_class is not cls:
            continue
        d = float(n.geom.distance(p))
        if d <= within and (best is None or (d, n.order_key) < best[:2]):
            best = (d, n.order_key, n)
    return None if best is None else best[2]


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
    return RelationStep(p.relation, first, second, landmark=p.landmark)


# --- select_ordinal ------------------------------------------------------------------------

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
    method = "select_ordinal"

    def detail(self) -> str:
        p = self.params
        if p.from_landmark is not None:
            text = f"{p.position} from {p.from_landmark!r}" + (f" along {p.along!r}" if p.along else "")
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
        side = self._side(ctx, cur)
        if side is None:
            return []
        if self.params.unit == "row":
            groups, (sx, sy) = _rows(ctx, cur, side)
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
        out: list[str] = []
        for members in groups.values():
            plots = all(ctx.node(m.id).object_class is ObjectClass.BUILDING for m in members)
            out += [m.id for m in self._pick_counted(count_row(members, plots=plots))]
        return ctx.ordered(out)

    def _pick_counted(self, counted: list[tuple[int, RowMember]]) -> list[RowMember]:
        """Pick by counted position (a missed house keeps its number); first/last/middle by order."""
        pos = self.params.position
        if not isinstance(pos, int) or not counted:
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


def same_place(a: Node, b: Node) -> bool:
    """Two nodes for one thing: their outlines overlap by half their union or more (IoU ≥ ½)."""
    inter = float(shapely.area(shapely.intersection(a.geom, b.geom)))
    return inter > 0 and inter >= 0.5 * (a.area + b.area - inter)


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


# --- nearest_to ----------------------------------------------------------------------------


@dataclass
class NearestStep(Step):
    name: str
    other: str | None = None
    cutoff: float = STRICT_CUTOFF
    method = "nearest_to"

    def detail(self) -> str:
        return repr(self.name) + (f" & {self.other!r}" if self.other else "")

    def run(self, ctx: Context, cur: Ids) -> Ids:
        if not cur:
            return []
        if is_uav(self.name):
            if ctx.uav is None:
                return []
            ref: shapely.Geometry = shapely.Point(ctx.uav)
            centre = (ctx.uav.x, ctx.uav.y)
        else:
            lms = match_landmarks(self.name, ctx.graph.landmark_nodes(), self.cutoff)
            if not lms:
                return []
            ref = shapely.union_all([lm.geom for lm in lms])
            centre = lms[0].centroid
            if self.other is not None:
                others = match_landmarks(self.other, ctx.graph.landmark_nodes(), self.cutoff)
                if not others:
                    return []
                ref = meeting_point(ref, shapely.union_all([lm.geom for lm in others]))
                c = ref.centroid
                centre = (c.x, c.y)

        def key(i: str) -> tuple[float, float, tuple[int, int]]:
            n = ctx.node(i)
            return float(ref.distance(shapely.Point(n.centroid))), distance(n.centroid, centre), n.order_key

        ranked = sorted(cur, key=key)
        return [next((i for i in ranked if not ctx.is_sighting(i)), ranked[0])]  # a landmark's sighting last

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if not is_uav(self.name):
            yield f"fuzzy name cut-off {self.cutoff:.0f} → {RELAXED_CUTOFF:.0f}", replace(self, cutoff=RELAXED_CUTOFF)
        if self.other is not None:
            yield f"nearest to {self.name!r} alone", replace(self, other=None, cutoff=RELAXED_CUTOFF)


@step_for(NearestTo)
def _nearest(p: OpParams) -> Step:
    assert isinstance(p, NearestTo)
    return NearestStep(p.name, p.other)


# --- the executor --------------------------------------------------------------------------


@dataclass
class _Outcome:
    ids: Ids
    note: str


class QueryExecutor:
    """Runs a :class:`QueryRequest` on one scene graph."""

    def __init__(self, graph: SceneGraph, rules: RelationParams | None = None) -> None:
        self.graph = graph
        self.rules = rules or graph.rules

    def run(self, req: QueryRequest) -> QueryResult:
        """Execute; raises :class:`shared.schemas.query.ChainError` only for a chain that does not bind."""
        steps = [STEPS[type(op.params)](op.params) for op in bind_chain(req.chain)]
        ctx = Context(self.graph, self.rules, req.uav_position)
        start = [lm.id for lm in self.graph.landmark_nodes()] + list(self.graph.objects)  # already in order
        inputs: list[Ids] = []
        cur = start
        trace: list[TraceStep] = []
        trials = 0
        failure = ""
        for i, step in enumerate(steps):
            inputs.append(cur)
            out = step.run(ctx, cur)
            if out:
                trace.append(TraceStep(method=step.method, detail=step.detail(), count=len(out)))
                cur = out
                continue
            if not req.relax or trials >= req.max_trials:
                failure = "relaxation is off" if not req.relax else f"no trials left (max_trials={req.max_trials})"
                trace.append(TraceStep(method=step.method, detail=step.detail(), count=0, note=failure))
                cur = []
                break
            trials += 1
            outcome = self._fallback(ctx, steps, inputs, i)
            trace.append(
                TraceStep(
                    method=step.method, detail=step.detail(), count=len(outcome.ids), fallback=True, note=outcome.note
                )
            )
            cur = outcome.ids
            if not cur:
                failure = "no candidates left to relax"
                break
        return self._result(ctx, cur, trace, trials, failure)

    def _fallback(self, ctx: Context, steps: list[Step], inputs: list[Ids], i: int) -> _Outcome:
        step, cur = steps[i], inputs[i]
        if step.backtrackable and _checks_an_ordinal(steps, i):
            widened = self._backtrack(ctx, steps, inputs, i, OrdinalStep)
            if widened is not None:
                return widened
        for note, relaxed in step.ladder(ctx):
            out = relaxed.run(ctx, cur)
            if out:
                steps[i] = relaxed
                return _Outcome(out, note)
        if step.backtrackable:
            widened = self._backtrack(ctx, steps, inputs, i, ChildStep)
            if widened is not None:
                return widened
        if isinstance(step, ClassStep):
            # Never another class in the target's place: only the landmarks (the anchor) remain.
            return _Outcome(
                [c for c in cur if ctx.node(c).layer is not Layer.OBJECT], "constraint dropped (landmarks only)"
            )
        return _Outcome(cur, "constraint dropped")

    def _backtrack(
        self, ctx: Context, steps: list[Step], inputs: list[Ids], i: int, kind: type[Step]
    ) -> _Outcome | None:
        """Widen the nearest upstream step of ``kind`` and re-run the steps up to ``i`` strictly."""
        j = next((k for k in range(i - 1, -1, -1) if isinstance(steps[k], kind)), None)
        if j is None:
            return None
        for note, relaxed in steps[j].ladder(ctx):
            cur = relaxed.run(ctx, inputs[j])
            staged = [cur]
            for k in range(j + 1, i + 1):
                if not cur:
                    break
                cur = steps[k].run(ctx, cur)
                staged.append(cur)
            if cur:
                steps[j] = relaxed
                for k in range(j + 1, i + 1):
                    inputs[k] = staged[k - j - 1]
                return _Outcome(cur, f"widened step {j + 1} {steps[j].method} ({note})")
        return None

    def _result(self, ctx: Context, cur: Ids, trace: list[TraceStep], trials: int, failure: str) -> QueryResult:
        cands = [i for i in cur if i != BLOCK_ID]
        lines = [_trace_line(t) for t in trace]
        if not cands:
            why = failure or "the chain ended with no candidates"
            lines.append(f"Query completed: nothing found ({why}).")
            return QueryResult(found=False, relaxed=trials > 0, trials=trials, trace=trace, trace_text=_join(lines))
        chosen = choose(ctx, cands)
        where = f"at ({chosen.centroid[0]:.1f}, {chosen.centroid[1]:.1f})"
        tail = f", distance = {distance(ctx.uav, chosen.centroid):.2f} m" if ctx.uav is not None else ""
        kind = "geo" if chosen.layer is Layer.LANDMARK else chosen.layer.value
        label = chosen.id + (f" {chosen.name}" if chosen.name and chosen.layer is Layer.LANDMARK else "")
        lines.append(
            f"Query completed: {_nodes(len(cands))} found — {label} ({kind}) {where}, "
            f"confidence {chosen.confidence:.2f}{tail}."
        )
        return QueryResult(
            found=True,
            node_id=chosen.id,
            node_layer=chosen.layer.value,
            node_class=chosen.object_class.value,
            position=Point2D(*chosen.centroid),
            candidates=cands[:MAX_CANDIDATES_LISTED],
            relaxed=trials > 0,
            trials=trials,
            confidence=min(max(chosen.confidence, 0.0), 1.0),
            trace=trace,
            trace_text=_join(lines),
        )


def _checks_an_ordinal(steps: list[Step], i: int) -> bool:
    """Is step ``i`` a check on what an ordinal picked (only filters between them)?"""
    for k in range(i - 1, -1, -1):
        if isinstance(steps[k], OrdinalStep):
            return True
        if not steps[k].backtrackable:
            return False
    return False


def choose(ctx: Context, ids: Ids) -> Node:
    """argmax confidence, objects before landmarks (and before a landmark's own sighting); ties:
    sightings, last seen, creation order."""
    nodes = [ctx.node(i) for i in ids]
    objects = [n for n in nodes if isinstance(n, ObjectNode)]
    pool: list[Node] = list(objects) if objects else [n for n in nodes if isinstance(n, LandmarkNode)] or nodes
    ranked = sorted(pool, key=lambda n: (-n.confidence, -n.sightings, -n.last_seen, n.order_key))
    return next((n for n in ranked if not ctx.is_sighting(n.id)), ranked[0])


def _nodes(n: int) -> str:
    return f"{n} node" if n == 1 else f"{n} nodes"


def _trace_line(t: TraceStep) -> str:
    head = f"{t.method}({t.detail})"
    if t.fallback:
        return f"{head} → 0 → fallback ({t.note}): {_nodes(t.count)}"
    if t.count == 0:
        return f"{head} → 0 ({t.note})" if t.note else f"{head} → 0"
    return f"{head} → {_nodes(t.count)}"


def _join(lines: list[str]) -> str:
    return "; ".join(lines[:-1]) + (". " if len(lines) > 1 else "") + lines[-1]
