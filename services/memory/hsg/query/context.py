"""What a chain runs against: the graph, its cached derivations, and the landmark predicates' helpers."""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.names import RELAXED_CUTOFF, STRICT_CUTOFF, match_landmarks
from services.memory.hsg.nodes import LandmarkNode, Node, ObjectNode
from services.memory.hsg.rules import (
    WITH_M,
    Frontage,
    facing,
    frontage,
    in_row,
    unblocked,
)
from services.memory.hsg.spine import junction_span, road_ends, spine
from shared.geometry import Point2D
from shared.schemas.vocab import LandmarkCategory, ObjectClass
from shared.settings.memory import RelationParams

Ids = list[str]


@dataclass
class _BuildingCache:
    """What depends on the buildings alone (and the static landmarks): kept across steps until a
    building appears or changes shape. A step mostly adds cars, and recomputing every road's front
    row after each one made a query's first run cost ten times its later ones."""

    shapes: int  # the graph's shape_version of buildings
    frontages: dict[str, dict[str, Frontage]] = field(default_factory=dict)  # _frontage(road id)
    fronting: dict[tuple[str, str], bool] = field(default_factory=dict)  # fronts(building id, landmark id)
    radius: float | None = None  # max_radius(BUILDING)
    tree: shapely.STRtree | None = None  # over the building objects' outlines (buildings_near)
    nodes: list[ObjectNode] = field(default_factory=list)  # the tree's nodes, by index


@dataclass
class _GraphCache:
    """What the landmark predicates derive from a graph state (kept while its version holds)."""

    version: int
    rules: RelationParams
    buildings: _BuildingCache
    radius: dict[ObjectClass, float] = field(default_factory=dict)
    near: dict[tuple[str, float], frozenset[str]] = field(default_factory=dict)  # near_nodes(id, r)
    facades: dict[str, NDArray[np.float64] | None] = field(default_factory=dict)  # facade(landmark id)
    owners: dict[tuple[str, ObjectClass], Node | None] = field(default_factory=dict)  # owner_of(id, class)
    fronting: dict[tuple[str, str], bool] = field(default_factory=dict)  # fronts(id, landmark id)


_CACHES: weakref.WeakKeyDictionary[SceneGraph, _GraphCache] = weakref.WeakKeyDictionary()


def graph_cache(graph: SceneGraph, rules: RelationParams) -> _GraphCache:
    c = _CACHES.get(graph)
    if c is None or c.version != graph.version or c.rules != rules:
        shapes = graph.shape_version.get(ObjectClass.BUILDING, 0)
        kept = c is not None and c.rules == rules and c.buildings.shapes == shapes
        c = _GraphCache(graph.version, rules, c.buildings if c is not None and kept else _BuildingCache(shapes))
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
    _ends: dict[tuple[str, bool], list[tuple[float, float]]] | None = None
    _junctions: dict[str, list[tuple[float, float]]] | None = None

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

    def road_ends(self, road: LandmarkNode, dead_ends: bool) -> list[tuple[float, float]]:
        """The ends of a road's centre line: its dead ends when it has any (``dead_ends``), else both.

        Cached per road: finding dead ends needs the union of every other road, and "at the end of
        X" asks it of each candidate node.
        """
        if self._ends is None:
            self._ends = {}
        key = (road.id, dead_ends)
        if key not in self._ends:
            others = None
            if dead_ends:
                geoms = [
                    o.geom
                    for o in self.graph.landmark_nodes()
                    if o.category is LandmarkCategory.ROAD and o.id != road.id
                ]
                others = shapely.union_all(geoms) if geoms else None
            self._ends[key], _ = road_ends(road.geom, others)
        return self._ends[key]

    def road_junctions(self, road: LandmarkNode) -> list[tuple[float, float]]:
        """Where other roads meet this one: stretches of its centre line (arc lengths), one per road
        that comes within a road's width of it; its two ends when no road does (cached per road)."""
        if self._junctions is None:
            self._junctions = {}
        if road.id not in self._junctions:
            line = spine(road.geom)
            width = 2.0 * float(road.geom.area) / max(float(road.geom.length), 1e-9)
            spans = [
                junction_span(line, o.geom)
                for o in self.graph.landmarks_within(road.geom, width)
                if o.category is LandmarkCategory.ROAD and o.id != road.id
            ]
            if not spans and not line.is_empty:
                spans = [(0.0, 0.0), (float(line.length), float(line.length))]
            self._junctions[road.id] = sorted(spans)
        return self._junctions[road.id]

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
        its driveway) — a vehicle at no building fronts it when nothing stands in between (cached
        for the graph's version: the relaxed readings ask again)."""
        c = graph_cache(self.graph, self.rules)
        cache = c.buildings.fronting if x.object_class is ObjectClass.BUILDING else c.fronting
        key = (x.id, lm.id)
        if key not in cache:
            cache[key] = self._fronts(x, lm)
        return cache[key]

    def _fronts(self, x: Node, lm: LandmarkNode) -> bool:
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
        cache = graph_cache(self.graph, self.rules).buildings.frontages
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

    def facade(self, lm: LandmarkNode) -> NDArray[np.float64] | None:
        """The unit normal of the landmark's facade that faces its frontage road (cached per landmark:
        every candidate in front of it asks the same)."""
        cache = graph_cache(self.graph, self.rules).facades
        if lm.id not in cache:
            cache[lm.id] = facing(lm, self.frontage_road(lm))
        return cache[lm.id]

    def max_radius(self, cls: ObjectClass) -> float:
        """The largest radius of an object of this class (search reaches per class: a road seen as
        an object is hundreds of metres long, a house is not)."""
        c = graph_cache(self.graph, self.rules)
        if cls is ObjectClass.BUILDING:
            if c.buildings.radius is None:
                c.buildings.radius = max(
                    (o.radius for o in self.graph.objects.values() if o.object_class is cls), default=0.0
                )
            return c.buildings.radius
        radius = c.radius
        if cls not in radius:
            radius[cls] = max((o.radius for o in self.graph.objects.values() if o.object_class is cls), default=0.0)
        return radius[cls]

    def buildings_near(self, geom: shapely.Geometry, r: float) -> list[Node]:
        """Building objects and landmarks within ``r`` metres of ``geom`` (what can stand in between).

        The objects come from a tree over the buildings alone (kept until a building changes): a
        grid search around a road's reach walked every car and cell of hundreds of metres, once per
        building of its front row. The tree's candidates are tested by the exact distance as before.
        """
        cache = graph_cache(self.graph, self.rules).buildings
        if cache.tree is None:
            cache.nodes = [o for o in self.graph.objects.values() if o.object_class is ObjectClass.BUILDING]
            cache.tree = shapely.STRtree(np.array([o.geom for o in cache.nodes], dtype=object))
        out: list[Node] = []
        if cache.nodes:
            idx = cache.tree.query(geom, predicate="dwithin", distance=r + 1e-6)
            near = [cache.nodes[i] for i in sorted(idx.tolist())]
            if near:
                gaps = shapely.distance(geom, np.array([o.geom for o in near], dtype=object))
                out = [o for o, d in zip(near, gaps.tolist(), strict=True) if d <= r]
        out += [lm for lm in self.graph.landmarks_within(geom, r) if lm.object_class is ObjectClass.BUILDING]
        return out


def same_place(a: Node, b: Node) -> bool:
    """Two nodes for one thing: their outlines overlap by half their union or more (IoU ≥ ½)."""
    inter = float(shapely.area(shapely.intersection(a.geom, b.geom)))
    return inter > 0 and inter >= 0.5 * (a.area + b.area - inter)


def owner_of(ctx: Context, y: Node, cls: ObjectClass) -> Node | None:
    """The node of class ``cls`` a vehicle belongs to: the first one straight ahead of or behind it
    along its heading within WITH_M (a driveway leads to its house), else the nearest within WITH_M;
    cached for the graph's version."""
    cache = graph_cache(ctx.graph, ctx.rules).owners
    key = (y.id, cls)
    if key not in cache:
        cache[key] = _owner_of(ctx, y, cls)
    return cache[key]


def _owner_of(ctx: Context, y: Node, cls: ObjectClass) -> Node | None:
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
