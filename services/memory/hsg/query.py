"""The operation-chain executor with the paper's relaxation (Algorithm 2) and a readable trace.

A chain from :mod:`shared.schemas.query` is bound to typed parameter models (``bind_chain``); each
bound operation becomes a :class:`Step` through a registry keyed by the parameter model's type, so
no method name is ever looked up with ``getattr``.

Execution starts from every landmark and object node. When a step empties the candidate set and
relaxation is on, that constraint is relaxed (one *trial* per relaxed step, at most ``max_trials``):

1. the step's own ladder, most specific first — a relation widens to its kin and then to
   geometric nearness (``adjacent_to → +near_corner,contains → … → near``), a colour widens to its
   family, then to unknown colours, a name lowers its fuzzy cut-off, an ordinal is clamped;
2. for a filter, the nearest upstream ``get_child_nodes`` is widened instead and the steps in between
   re-run (a white car just outside the road polygon beats any car inside it);
3. the step is dropped (the candidates before it are kept — the paper's "fallback: 1 node", which may
   end on the landmark itself).

The answer is the candidate with the highest confidence (objects before landmarks; ties by
sightings, recency, then creation order); an empty result is ``found=False`` with the reason.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np
import shapely

from services.memory.hsg.colors import family
from services.memory.hsg.graph import BLOCK_ID, SceneGraph
from services.memory.hsg.names import RELAXED_CUTOFF, STRICT_CUTOFF, is_uav, match_landmarks
from services.memory.hsg.nodes import LandmarkNode, Node, ObjectNode
from services.memory.hsg.rules import DIRECTIONS, neighbour_directions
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
from shared.schemas.vocab import Color, EdgeRelation, ObjectClass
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


@dataclass
class Context:
    graph: SceneGraph
    rules: RelationParams
    uav: Point2D | None

    def node(self, node_id: str) -> Node:
        return self.graph.node(node_id)

    def ordered(self, ids: set[str] | Ids) -> Ids:
        return sorted(set(ids), key=self.graph.rank.__getitem__)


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
    method = "get_child_nodes"

    def detail(self) -> str:
        rels = ",".join(r.value for r in self.relations)
        return f"relation_type={rels}" + ("+near" if self.near else "")

    def run(self, ctx: Context, cur: Ids) -> Ids:
        out = ctx.graph.children(cur, self.relations)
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
            step = ChildStep(rels, near)
            yield f"{self.detail().split('=', 1)[1]} → {step.detail().split('=', 1)[1]}", step
            last = (rels, near)


@step_for(GetChildNodes)
def _children(p: OpParams) -> Step:
    assert isinstance(p, GetChildNodes)
    return ChildStep(tuple(p.relation_type))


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
        return c is want or (self.level >= 1 and c in family(want))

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
        return c is self.colour or (self.colour_level >= 1 and c in family(self.colour))

    def text(self) -> str:
        parts = []
        if self.colour is not None and self.colour_level < 2:
            parts.append(self.colour.value + ("~" if self.colour_level else ""))
        parts.append("/".join(sorted(c.value for c in self.classes)) if self.classes else "node")
        return " ".join(parts)


EDGE_RELATIONS = {r.value: r for r in EdgeRelation}


@dataclass
class RelationStep(Step):
    relation: str
    first: Description
    second: Description
    widen: int = 0  # 1: directions with their neighbours, other relations → near; 2: between → next to either
    method = "filter_by_relation"
    backtrackable = True

    def detail(self) -> str:
        if self.relation == "between":
            return f"between {self.first.text()} and {self.second.text()}"
        return f"{self.relation} {self.first.text()}"

    def run(self, ctx: Context, cur: Ids) -> Ids:
        return [i for i in cur if self._holds(ctx, ctx.node(i))]

    def _holds(self, ctx: Context, x: Node) -> bool:
        if self.relation == "between":
            return self._between(ctx, x)
        if self.relation == "near" or (self.widen >= 1 and self.relation not in _DIRECTION_NAMES):
            return any(self.first.matches(ctx.node(y)) for y in near_nodes(ctx, x, ctx.rules.near_m))
        rels = [EDGE_RELATIONS[self.relation]]
        if self.widen >= 1:
            rels += list(neighbour_directions(rels[0]))
        return any(self.first.matches(ctx.node(y)) for r in rels for y in ctx.graph.related_to(x.id, r))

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

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        step = self
        coloured = [d for d in (self.first, self.second) if d.colour is not None]
        if coloured:
            step = replace(step, first=replace(step.first, colour_level=1), second=replace(step.second, colour_level=1))
            yield "neighbour colours → their families", step
            step = replace(step, first=replace(step.first, colour_level=2), second=replace(step.second, colour_level=2))
            yield "neighbour colours dropped", step
        if self.relation == "between":
            step = replace(step, widen=1)
            yield "between → any neighbours on two sides", step
            step = replace(step, widen=2)
            yield "between → next to either", step
        elif self.relation != "near":
            step = replace(step, widen=1)
            what = "with the neighbouring directions" if self.relation in _DIRECTION_NAMES else "near"
            yield f"{self.relation} → {what}", step


_DIRECTION_NAMES = frozenset(r.value for r in DIRECTIONS)
CONE_COS = math.cos(math.radians(45.0))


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
    return RelationStep(p.relation, first, second)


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
    method = "select_ordinal"

    def detail(self) -> str:
        p = self.params
        text = f"{p.position} from {p.from_side}" + (" (rows)" if p.unit == "row" else "")
        return text + (f" seen from {p.viewer}" if p.viewer else "")

    def run(self, ctx: Context, cur: Ids) -> Ids:
        if not cur:
            return []
        side = self._side(ctx, cur)
        if side is None:
            return []
        sx, sy = side
        groups = self._groups(ctx, cur)
        keyed = []
        for members in groups:
            proj = sum(ctx.node(m).centroid[0] * sx + ctx.node(m).centroid[1] * sy for m in members) / len(members)
            keyed.append((-proj, min(ctx.node(m).order_key for m in members), members))
        keyed.sort()
        picks = self._pick(len(keyed))
        return ctx.ordered([m for k in picks for m in keyed[k][2]])

    def _groups(self, ctx: Context, cur: Ids) -> list[Ids]:
        if self.params.unit == "object":
            return [[i] for i in cur]
        by_row: dict[str, Ids] = {}
        for i in cur:
            by_row.setdefault(ctx.graph.rows.row_of.get(i, i), []).append(i)
        return list(by_row.values())

    def _pick(self, n: int) -> list[int]:
        pos = self.params.position
        if pos == "first":
            return [0]
        if pos == "last":
            return [n - 1]
        if pos == "middle":
            return [(n - 1) // 2] if n % 2 else [n // 2 - 1, n // 2]
        assert isinstance(pos, int)
        if pos <= n:
            return [pos - 1]
        return [n - 1] if self.clamp else []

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
        if isinstance(self.params.position, int) and not self.clamp:
            yield f"position {self.params.position} → the last one", replace(self, clamp=True)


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
    cutoff: float = STRICT_CUTOFF
    method = "nearest_to"

    def detail(self) -> str:
        return repr(self.name)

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

        def key(i: str) -> tuple[float, float, tuple[int, int]]:
            n = ctx.node(i)
            return float(ref.distance(shapely.Point(n.centroid))), distance(n.centroid, centre), n.order_key

        return [min(cur, key=key)]

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if not is_uav(self.name):
            yield f"fuzzy name cut-off {self.cutoff:.0f} → {RELAXED_CUTOFF:.0f}", replace(self, cutoff=RELAXED_CUTOFF)


@step_for(NearestTo)
def _nearest(p: OpParams) -> Step:
    assert isinstance(p, NearestTo)
    return NearestStep(p.name)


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
        for note, relaxed in step.ladder(ctx):
            out = relaxed.run(ctx, cur)
            if out:
                steps[i] = relaxed
                return _Outcome(out, note)
        if step.backtrackable:
            widened = self._backtrack(ctx, steps, inputs, i)
            if widened is not None:
                return widened
        return _Outcome(cur, "constraint dropped")

    def _backtrack(self, ctx: Context, steps: list[Step], inputs: list[Ids], i: int) -> _Outcome | None:
        """Widen the nearest upstream get_child_nodes and re-run the steps up to ``i`` strictly."""
        j = next((k for k in range(i - 1, -1, -1) if isinstance(steps[k], ChildStep)), None)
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
                return _Outcome(cur, f"widened step {j + 1} get_child_nodes ({note})")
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


def choose(ctx: Context, ids: Ids) -> Node:
    """argmax confidence, objects before landmarks; ties: sightings, last seen, creation order."""
    nodes = [ctx.node(i) for i in ids]
    objects = [n for n in nodes if isinstance(n, ObjectNode)]
    pool: list[Node] = list(objects) if objects else [n for n in nodes if isinstance(n, LandmarkNode)] or nodes
    return min(pool, key=lambda n: (-n.confidence, -n.sightings, -n.last_seen, n.order_key))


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
