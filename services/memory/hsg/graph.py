"""The hierarchical scene graph: block → landmarks (priors) → objects (merged detections).

Objects live in an incremental grid index, landmarks in a shapely STRtree (they never change).
Every detection batch is merged (:mod:`merge`), then the rule edges of each touched object are
recomputed from the current geometry (:mod:`rules`) and the parking rows through it are regrouped
(:mod:`rows`). Because every rule is a pure function of node states, :meth:`SceneGraph.from_state`
(a snapshot) rebuilds exactly the graph that incremental updates produced.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np
import shapely
import shapely.errors

from services.memory.hsg.edges import EdgeStore
from services.memory.hsg.index import GridIndex
from services.memory.hsg.merge import MergeConfig, Sighting, assign
from services.memory.hsg.nodes import (
    BlockNode,
    LandmarkNode,
    Node,
    ObjectNode,
    as_outline,
    make_polygon,
    outline_centroid,
    rect_dims,
)
from services.memory.hsg.rows import RowIndex
from services.memory.hsg.rules import (
    OBJECT_RULE_RELATIONS,
    landmark_object_relations,
    landmark_pair_relations,
    neighbour_relations,
)
from shared.geometry import Point2D
from shared.schemas.detection import Detection
from shared.schemas.memory import Layer, SceneEdge, SceneGraphView, SceneNode
from shared.schemas.priors import GeoPriors
from shared.schemas.vocab import Color, EdgeRelation, LandmarkCategory, ObjectClass
from shared.settings.memory import RelationParams

log = logging.getLogger("geonav.memory.hsg")

#: Objects with a larger radius (m) are "large" for the search bounds of the hot paths.
LARGE_RADIUS_M = 15.0

BLOCK_ID = "block"
GRID_CELL_M = 8.0
UNION_SIMPLIFY_M = 0.1
INSIDE_TOL_M = 0.5  # a sighting within the node's box (± this) adds nothing to an extended outline
REPUBLISH_AREA = 0.10  # an extended object republishes (edges recomputed) when its outline grew by 10 %
#: A roof standing mostly (this share of its area or more) on a road of the map is asphalt that
#: perception took for a roof: the priors say no building stands there. Such sightings are dropped
#: before merging — one of them would otherwise grow a "building" along the whole road.
ROOF_ON_ROAD_SHARE = 0.5
#: Nor does a building straddle a road: a roof with this share of its area on a road and pieces of
#: at least ROAD_ACROSS_PART_M2 on both sides of it is the road and the rows beside it, run together.
ROAD_ACROSS_SHARE = 0.1
ROAD_ACROSS_PART_M2 = 20.0


@dataclass
class ApplyStats:
    created: list[str] = field(default_factory=list)
    merged: list[str] = field(default_factory=list)
    skipped: int = 0
    on_road: int = 0  # roofs dropped because the map has a road where they stand


class SceneGraph:
    def __init__(
        self,
        priors: GeoPriors,
        rules: RelationParams | None = None,
        merge: MergeConfig | None = None,
        *,
        edges_enabled: bool = True,
    ) -> None:
        self.priors = priors
        self.rules = rules or RelationParams()
        self.merge = merge or MergeConfig()
        self.edges_enabled = edges_enabled
        b = priors.bounds
        outline = as_outline([(b.x_min, b.y_min), (b.x_max, b.y_min), (b.x_max, b.y_max), (b.x_min, b.y_max)])
        self.block = BlockNode(
            id=BLOCK_ID,
            seq=0,
            layer=Layer.BLOCK,
            object_class=ObjectClass.OTHER,
            outline=outline,
            centroid=((b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2),
            map_name=priors.map_name,
        )
        self.landmarks: dict[str, LandmarkNode] = {}
        for i, lm in enumerate(priors.landmarks):
            node = LandmarkNode.of(lm, i, self.rules.corner_min_turn_deg)
            self.landmarks[node.id] = node
        self._lm_list = list(self.landmarks.values())
        self._lm_geoms = np.array([lm.geom for lm in self._lm_list], dtype=object)
        self._lm_corners = np.array(
            [shapely.MultiPoint(lm.corners) if len(lm.corners) else shapely.MultiPoint() for lm in self._lm_list],
            dtype=object,
        )
        self._lm_tree = shapely.STRtree(self._lm_geoms)
        roads = [lm.geom for lm in self._lm_list if lm.category is LandmarkCategory.ROAD]
        self._roads = shapely.union_all(roads) if roads else None
        if self._roads is not None:
            shapely.prepare(self._roads)
        shapely.prepare(self._lm_geoms)  # containment tests against landmarks run for every object
        #: Position of every node in the canonical order (block, landmarks, objects by creation).
        self.rank: dict[str, int] = {BLOCK_ID: 0, **{lm.id: 1 + i for i, lm in enumerate(self._lm_list)}}
        self.objects: dict[str, ObjectNode] = {}
        self.grid = GridIndex(GRID_CELL_M)
        self.edges = EdgeStore()
        self.rows = RowIndex()
        self._seq = 0
        self._counters: dict[str, int] = {}
        self._max_radius = 0.0  # over every object (query reaches)
        self._max_length = 0.0
        # The hot paths (merge candidates, rule edges of a touched node) bound their grid searches by
        # the size of ordinary objects; the few large ones (roads, lots, lawns, tree belts) are kept
        # apart and tested directly, so one 150 m blob no longer turns every search into a full scan.
        self._large: dict[str, ObjectNode] = {}
        self._small_max_radius = 0.0
        self._small_max_length = 0.0
        self.version = 0
        #: The version at which an object of each class last appeared or changed shape: what a
        #: derivation over one class (a road's front row of buildings) is valid for across steps.
        self.shape_version: dict[ObjectClass, int] = {}
        self._static_edges()

    # --- construction ----------------------------------------------------------------------

    def _static_edges(self) -> None:
        for lm in self._lm_list:
            self.edges.add(BLOCK_ID, lm.id, EdgeRelation.CONTAINS)
            self.edges.add(lm.id, BLOCK_ID, EdgeRelation.PART_OF)
        if not self.edges_enabled or len(self._lm_list) < 2:
            return
        reach = max(self.rules.landmark_adjacent_m, self.rules.landmark_direction_m)
        left, right = self._lm_tree.query(self._lm_geoms, predicate="dwithin", distance=reach)
        for i, j in zip(left.tolist(), right.tolist(), strict=True):
            if i < j:
                for u, v, rel in landmark_pair_relations(self._lm_list[i], self._lm_list[j], self.rules):
                    self.edges.add(u, v, rel)

    # --- lookup ----------------------------------------------------------------------------

    def node(self, node_id: str) -> Node:
        if node_id == BLOCK_ID:
            return self.block
        found: Node | None = self.objects.get(node_id) or self.landmarks.get(node_id)
        if found is None:
            raise KeyError(node_id)
        return found

    def __contains__(self, node_id: object) -> bool:
        return node_id == BLOCK_ID or node_id in self.objects or node_id in self.landmarks

    def nodes(self) -> Iterator[Node]:
        """Every node, block first, then landmarks and objects in creation order."""
        yield self.block
        yield from self._lm_list
        yield from self.objects.values()

    @property
    def max_object_radius(self) -> float:
        """An upper bound of every object's radius (for search reaches)."""
        return self._max_radius

    def landmark_nodes(self) -> list[LandmarkNode]:
        return self._lm_list

    def objects_within(self, x: float, y: float, r: float) -> Iterator[tuple[ObjectNode, float]]:
        """Objects whose centroid is within ``r`` metres, with the distance."""
        for key, _, _, _, d in self.grid.within(x, y, r):
            yield self.objects[key], d

    def objects_reaching(self, x: float, y: float, reach: float) -> list[ObjectNode]:
        """Objects whose outline may come within ``reach`` of (x, y): those whose centroid is within
        ``reach`` plus their own radius (ordinary ones by grid, the few large ones directly), so a
        road seen as an object does not widen every search to the whole map."""
        large = self._large
        out = [o for o, _ in self.objects_within(x, y, reach + self._small_max_radius) if o.id not in large]
        out += [o for o in large.values() if math.hypot(o.centroid[0] - x, o.centroid[1] - y) <= reach + o.radius]
        return out

    def landmarks_within(self, geom: shapely.Geometry, r: float) -> list[LandmarkNode]:
        idx = self._lm_tree.query(geom, predicate="dwithin", distance=r)
        return [self._lm_list[i] for i in sorted(idx.tolist())]

    def children(self, ids: Iterable[str], relations: Iterable[EdgeRelation]) -> set[str]:
        """R(u) for every current node u and relation R (same_row: the whole row)."""
        rels = tuple(relations)
        out: set[str] = set()
        for u in ids:
            for rel in rels:
                if rel is EdgeRelation.SAME_ROW:
                    out.update(m for m in self.rows.members(u) if m != u)
                else:
                    out |= self.edges.targets(u, rel)
        return out

    def related_to(self, x: str, rel: EdgeRelation) -> set[str]:
        """Every y such that "x is ``rel`` of y" (an edge y —rel→ x)."""
        if rel is EdgeRelation.SAME_ROW:
            return {m for m in self.rows.members(x) if m != x}
        return set(self.edges.sources(x, rel))

    # --- updates ---------------------------------------------------------------------------

    def apply(self, detections: Sequence[Detection], step: int) -> ApplyStats:
        """Merge one frame's detections; returns which nodes were created and which merged."""
        stats = ApplyStats()
        if not detections:
            return stats
        sightings = [Sighting.of(d, i) for i, d in enumerate(detections)]
        kept = [s for s in sightings if not self._roof_on_road(s)]
        stats.on_road = len(sightings) - len(kept)
        sightings = kept
        targets = assign(sightings, self._merge_candidates, self.merge)
        touched: list[ObjectNode] = []
        for s, target in zip(sightings, targets, strict=True):
            try:
                if target is None:
                    node = self._create(s, step)
                    stats.created.append(node.id)
                    touched.append(node)
                else:
                    node = self.objects[target]
                    if self._absorb(node, s, step):
                        touched.append(node)
                    stats.merged.append(node.id)
            except (shapely.errors.GEOSException, ValueError) as exc:
                # One unusable outline must not stall the episode: skip that detection, keep the frame.
                stats.skipped += 1
                log.warning("step %d: skipped a %s detection with unusable geometry: %s", step, s.object_class, exc)
        self._refresh(touched)
        self.version += 1
        for node in touched:
            self.shape_version[node.object_class] = self.version
        return stats

    def _roof_on_road(self, s: Sighting) -> bool:
        """Does the map put a road under most of this roof, or right across it?"""
        if s.object_class is not ObjectClass.BUILDING or self._roads is None or s.area <= 0:
            return False
        if not self._roads.intersects(s.geom):
            return False
        try:
            on_road = float(shapely.area(shapely.intersection(self._roads, s.geom)))
            if on_road >= ROOF_ON_ROAD_SHARE * s.area:
                return True
            if on_road < ROAD_ACROSS_SHARE * s.area:
                return False
            rest = shapely.difference(s.geom, self._roads)
        except shapely.errors.GEOSException:
            return False
        sides = [g for g in getattr(rest, "geoms", [rest]) if float(g.area) >= ROAD_ACROSS_PART_M2]
        return len(sides) >= 2

    def _merge_candidates(self, s: Sighting) -> Iterator[tuple[ObjectNode, float]]:
        far = self.merge.gate.half_length_factor * s.length
        r = max(s.radius + self._small_max_radius, far)
        large = self._large
        for node, d in self.objects_within(s.centroid[0], s.centroid[1], r):
            if node.object_class is s.object_class and node.id not in large:
                yield node, d
        for node in large.values():
            if node.object_class is s.object_class:
                d = math.hypot(node.centroid[0] - s.centroid[0], node.centroid[1] - s.centroid[1])
                if d <= max(s.radius + node.radius, far):
                    yield node, d

    def _create(self, s: Sighting, step: int) -> ObjectNode:
        k = self._counters.get(s.object_class.value, 0) + 1
        self._counters[s.object_class.value] = k
        node = ObjectNode(
            id=f"{s.object_class.value}_{k:04d}",
            seq=self._seq,
            layer=Layer.OBJECT,
            object_class=s.object_class,
            outline=s.outline.copy(),
            centroid=s.centroid,
            weight=max(s.score, 1e-6),
            estimate=s.centroid,
            best_outline=s.outline.copy(),
            best_centroid=s.centroid,
            best_score=s.score,
            est_dims=(s.length, s.width, s.heading),
            length=s.length,
            width=s.width,
            heading=s.heading,
            emb_sum=None if s.embedding is None else s.embedding.copy(),
            conf=s.score,
            first=step,
            last=step,
            count=1,
            phrase=s.phrase,
            prebuilt=s.geom,
        )
        node.color_mass = _mass({}, {}, s)
        node.set_votes(_vote({}, s))
        self._seq += 1
        self.objects[node.id] = node
        self.rank[node.id] = 1 + len(self._lm_list) + node.seq
        self._index(node)
        return node

    def _absorb(self, node: ObjectNode, s: Sighting, step: int) -> bool:
        """Fold a sighting into the node; True when its published geometry changed."""
        node.count += 1
        node.first = min(node.first, step)
        node.last = max(node.last, step)
        node.conf = 1.0 - (1.0 - node.conf) * (1.0 - s.score)
        node.color_mass = _mass(node.color_mass, node.color_votes, s)
        node.set_votes(_vote(node.color_votes, s))
        if s.embedding is not None and (node.emb_sum is None or node.emb_sum.shape == s.embedding.shape):
            node.emb_sum = s.embedding.copy() if node.emb_sum is None else node.emb_sum + s.embedding
        if s.phrase:
            node.phrase = s.phrase
        w = max(s.score, 1e-6)
        reshaped = False
        if node.compact:
            total = node.weight + w
            node.estimate = (
                (node.estimate[0] * node.weight + s.centroid[0] * w) / total,
                (node.estimate[1] * node.weight + s.centroid[1] * w) / total,
            )
            node.weight = total
            if s.score > node.best_score:
                node.best_outline, node.best_centroid, node.best_score = s.outline.copy(), s.centroid, s.score
                node.est_dims = (s.length, s.width, s.heading)
                reshaped = True
        else:
            node.best_score = max(node.best_score, s.score)
            node.weight += w
            if _inside_box(s.outline, node.best_outline, INSIDE_TOL_M):
                return False  # seen again from another pose: nothing new to add to its outline
            before = float(node.geom.area)
            node.best_outline = _union_outline(make_polygon(node.best_outline), s.geom)
            node.estimate = node.best_centroid = outline_centroid(node.best_outline)
            node.est_dims = rect_dims(node.best_outline)
            reshaped = abs(float(make_polygon(node.best_outline).area) - before) > REPUBLISH_AREA * max(before, 1.0)
        return self._publish(node, reshaped)

    def _publish(self, node: ObjectNode, reshaped: bool) -> bool:
        """Publish the estimate when it moved more than ``republish_m`` or changed shape."""
        dx, dy = node.estimate[0] - node.centroid[0], node.estimate[1] - node.centroid[1]
        # A 100 m lawn whose centroid moves 30 cm as it grows has not moved in any way a query sees.
        limit = self.merge.gate.republish_m if node.compact else max(self.merge.gate.republish_m, 0.05 * node.radius)
        if not reshaped and dx * dx + dy * dy <= limit**2:
            return False
        node.centroid = node.estimate
        node.length, node.width, node.heading = node.est_dims
        if node.compact:
            node.outline = node.best_outline + (np.array(node.estimate) - np.array(node.best_centroid))
        else:
            node.outline = node.best_outline.copy()
        node.refresh_geometry()
        self._index(node)
        return True

    def _index(self, node: ObjectNode) -> None:
        self.grid.put(node.id, node.centroid[0], node.centroid[1], node.radius)
        self._max_radius = max(self._max_radius, node.radius)
        self._max_length = max(self._max_length, node.length)
        if node.radius > LARGE_RADIUS_M:
            self._large[node.id] = node
        else:
            self._small_max_radius = max(self._small_max_radius, node.radius)
            self._small_max_length = max(self._small_max_length, node.length)

    def _refresh(self, touched: Sequence[ObjectNode]) -> None:
        """Recompute the rule edges of the touched objects and regroup the rows through them."""
        if not self.edges_enabled:
            return
        seeds: set[str] = set()
        for node in sorted(touched, key=lambda n: n.seq):
            seeds |= self._refresh_node(node)
        removed, created = self.rows.regroup(seeds, self.objects.__getitem__)
        old_pairs = {pair for members in removed for pair in itertools.pairwise(members)}
        new_pairs = {pair for members in created for pair in itertools.pairwise(members)}
        for a, b in old_pairs - new_pairs:
            self.edges.remove(a, b, EdgeRelation.SAME_ROW)
            self.edges.remove(b, a, EdgeRelation.SAME_ROW)
        for a, b in new_pairs - old_pairs:
            self.edges.add(a, b, EdgeRelation.SAME_ROW)
            self.edges.add(b, a, EdgeRelation.SAME_ROW)
        in_rows = {m for members in created for m in members}
        for members in removed:
            for m in members:
                if m not in in_rows:
                    for key in ("row_id", "row_index", "row_size"):
                        self.objects[m].extras.pop(key, None)
        for members in created:
            rid = self.rows.row_of[members[0]]
            for i, m in enumerate(members):
                self.objects[m].extras.update(row_id=rid, row_index=str(i), row_size=str(len(members)))

    def _landmark_candidates(self, node: ObjectNode, reach: float) -> np.ndarray:
        """Indices of the landmarks within ``reach`` of the node (STRtree), ascending."""
        return np.sort(self._lm_tree.query(node.geom, predicate="dwithin", distance=reach))

    def _object_reach(self, node: ObjectNode, other_radius: float, other_length: float) -> float:
        """How far another object of that size can be and still get a rule edge with ``node``."""
        p = self.rules
        return max(
            p.object_direction_m,
            math.hypot(p.across_max_m, p.across_lateral_m),
            math.hypot(p.row_side_spacing_m, p.row_side_offset_m),
            (node.length + other_length) / 2 + p.row_inline_gap_m,
            node.radius + other_radius + p.object_adjacent_m,
        )

    def _neighbours(self, node: ObjectNode) -> list[ObjectNode]:
        """Every object that can share a rule edge with ``node`` (ordinary ones by grid, large ones directly)."""
        large = self._large
        reach = self._object_reach(node, self._small_max_radius, self._small_max_length)
        cx, cy = node.centroid
        out = [o for o, _ in self.objects_within(cx, cy, reach) if o is not node and o.id not in large]
        for o in large.values():
            if o is not node and math.hypot(o.centroid[0] - cx, o.centroid[1] - cy) <= self._object_reach(
                node, o.radius, o.length
            ):
                out.append(o)
        return out

    def _refresh_node(self, node: ObjectNode) -> set[str]:
        p = self.rules
        if node.id in self.edges.inn or node.id in self.edges.out:  # a new node has none yet
            self.edges.drop_incident(node.id, OBJECT_RULE_RELATIONS)
        idx = self._landmark_candidates(node, max(p.landmark_direction_m, p.landmark_adjacent_m, p.corner_max_gap_m))
        if len(idx):
            lms = [self._lm_list[i] for i in idx.tolist()]
            for lm_id, rel in landmark_object_relations(node, lms, self._lm_geoms[idx], self._lm_corners[idx], p):
                self.edges.add(lm_id, node.id, rel)
        edges, links = neighbour_relations(node, self._neighbours(node), p)
        add = self.edges.add
        for u, v, rel in edges:
            add(u, v, rel)
        return self.rows.set_links(node.id, links)

    # --- views -----------------------------------------------------------------------------

    def scene_node(self, node: Node, *, polygons: bool = False, embeddings: bool = False) -> SceneNode:
        """The node as served (embedding and outline only when asked for)."""
        emb = None
        if embeddings and isinstance(node, ObjectNode):
            e = node.embedding()
            emb = None if e is None else [float(v) for v in e]
        color = node.color
        return SceneNode(
            id=node.id,
            layer=node.layer,
            object_type=_object_type(node),
            name=node.name,
            bbox=node.bbox,
            position=Point2D(float(node.centroid[0]), float(node.centroid[1])),
            color=None if color is None else color.value,
            confidence=min(max(float(node.confidence), 0.0), 1.0),
            first_seen=node.first_seen,
            last_seen=node.last_seen,
            sightings=node.sightings,
            attributes=node.attributes(),
            polygon=[Point2D(float(x), float(y)) for x, y in node.outline.tolist()] if polygons else None,
            embedding=emb,
        )

    def counts(self) -> dict[str, int]:
        out = {Layer.BLOCK.value: 1, Layer.LANDMARK.value: len(self.landmarks), Layer.OBJECT.value: len(self.objects)}
        out["edges"] = len(self.edges)
        for rel, n in sorted(self.edges.per_relation.items()):
            if n:
                out[f"edges.{rel.value}"] = n
        return out

    def view(self, episode_id: str, *, polygons: bool = False, embeddings: bool = False) -> SceneGraphView:
        """Node-link JSON: nodes in layer/creation order, edges sorted (source, relation, target)."""
        return SceneGraphView(
            episode_id=episode_id,
            nodes=[self.scene_node(n, polygons=polygons, embeddings=embeddings) for n in self.nodes()],
            edges=[SceneEdge(source=u, target=v, relation=rel.value) for u, v, rel in self.edges],
            counts=self.counts(),
        )

    def to_networkx(self) -> nx.MultiDiGraph:
        """The graph as a networkx MultiDiGraph (edge key = relation), for algorithms and node-link I/O."""
        return view_to_networkx(self.view("graph"))

    # --- snapshot --------------------------------------------------------------------------

    def dump_state(self) -> dict[str, Any]:
        """Everything the graph needs to be rebuilt exactly (edges and rows are derived)."""
        return {
            "seq": self._seq,
            "counters": dict(sorted(self._counters.items())),
            "max_radius": self._max_radius,
            "max_length": self._max_length,
            "objects": [_dump_object(n) for n in self.objects.values()],
        }

    @classmethod
    def from_state(
        cls,
        priors: GeoPriors,
        state: dict[str, Any],
        rules: RelationParams | None = None,
        merge: MergeConfig | None = None,
        *,
        edges_enabled: bool = True,
    ) -> SceneGraph:
        g = cls(priors, rules, merge, edges_enabled=edges_enabled)
        g._seq = int(state["seq"])
        g._counters = {str(k): int(v) for k, v in state["counters"].items()}
        for raw in state["objects"]:
            node = _load_object(raw)
            g.objects[node.id] = node
            g.rank[node.id] = 1 + len(g._lm_list) + node.seq
            g._index(node)
        g._max_radius = max(g._max_radius, float(state["max_radius"]))
        g._max_length = max(g._max_length, float(state["max_length"]))
        g._refresh(list(g.objects.values()))
        return g


def _union_outline(a: shapely.Polygon, b: shapely.Polygon) -> np.ndarray:
    """Outline of the union of two sightings of an extended object (largest part, holes dropped).

    Perception masks can be self-intersecting; both inputs are repaired first, and if GEOS still
    rejects the union the larger sighting is kept rather than failing the whole frame.
    """
    a, b = _valid(a), _valid(b)
    try:
        u = shapely.union(a, b)
    except shapely.errors.GEOSException:
        u = a if a.area >= b.area else b
    parts = [g for g in getattr(u, "geoms", [u]) if isinstance(g, shapely.Polygon) and not g.is_empty]
    best = max(parts, key=lambda g: g.area) if parts else a
    simple = shapely.Polygon(best.exterior).simplify(UNION_SIMPLIFY_M)
    if not isinstance(simple, shapely.Polygon) or simple.is_empty or not simple.is_valid:
        simple = shapely.Polygon(best.exterior)
    return np.asarray(simple.exterior.coords, dtype=np.float64)[:-1]


def _inside_box(outline: np.ndarray, container: np.ndarray, tol: float) -> bool:
    """Whether an outline's bounding box lies within another's (grown by ``tol``)."""
    lo, hi = container.min(axis=0) - tol, container.max(axis=0) + tol
    return bool((outline.min(axis=0) >= lo).all() and (outline.max(axis=0) <= hi).all())


def _valid(p: shapely.Polygon) -> shapely.Polygon:
    return p if p.is_valid else make_polygon(np.asarray(p.exterior.coords, dtype=np.float64)[:-1])


def _vote(votes: dict[str, float], s: Sighting) -> dict[str, float]:
    """One vote per sighting; the colour confidence only breaks ties."""
    if s.color is None:
        return votes
    out = dict(votes)
    out[s.color.value] = out.get(s.color.value, 0.0) + 1.0 + 1e-3 * s.color_confidence
    return out


def _mass(mass: dict[str, float], votes: dict[str, float], s: Sighting) -> dict[str, float]:
    """Colour observations as probability mass: a sighting's distribution when it carried one, else
    one unit on its colour; stays empty (the votes say it all) until a distribution arrives."""
    if not s.color_dist and not mass:
        return mass
    out = dict(mass) if mass else {k: float(round(v)) for k, v in votes.items()}
    if s.color_dist:
        for c, p in s.color_dist:
            out[c.value] = out.get(c.value, 0.0) + p
    elif s.color is not None:
        out[s.color.value] = out.get(s.color.value, 0.0) + 1.0
    return out


def _object_type(node: Node) -> str:
    if isinstance(node, LandmarkNode):
        return node.category.value
    if isinstance(node, BlockNode):
        return "block"
    return node.object_class.value


def _dump_object(n: ObjectNode) -> dict[str, Any]:
    out = _dump_object_fields(n)
    if n.color_mass:  # only sightings with a colour distribution make one (older snapshots lack it)
        out["mass"] = dict(sorted(n.color_mass.items()))
    return out


def _dump_object_fields(n: ObjectNode) -> dict[str, Any]:
    return {
        "id": n.id,
        "seq": n.seq,
        "class": n.object_class.value,
        "outline": n.outline.tolist(),
        "centroid": list(n.centroid),
        "weight": n.weight,
        "estimate": list(n.estimate),
        "est_dims": list(n.est_dims),
        "best_outline": n.best_outline.tolist(),
        "best_centroid": list(n.best_centroid),
        "best_score": n.best_score,
        "length": n.length,
        "width": n.width,
        "heading": n.heading,
        "votes": dict(sorted(n.color_votes.items())),
        "emb_sum": None if n.emb_sum is None else n.emb_sum.tolist(),
        "conf": n.conf,
        "first": n.first,
        "last": n.last,
        "count": n.count,
        "phrase": n.phrase,
    }


def _load_object(raw: dict[str, Any]) -> ObjectNode:
    node = ObjectNode(
        id=str(raw["id"]),
        seq=int(raw["seq"]),
        layer=Layer.OBJECT,
        object_class=ObjectClass(raw["class"]),
        outline=as_outline(raw["outline"]),
        centroid=(float(raw["centroid"][0]), float(raw["centroid"][1])),
        weight=float(raw["weight"]),
        estimate=(float(raw["estimate"][0]), float(raw["estimate"][1])),
        est_dims=(float(raw["est_dims"][0]), float(raw["est_dims"][1]), float(raw["est_dims"][2])),
        best_outline=as_outline(raw["best_outline"]),
        best_centroid=(float(raw["best_centroid"][0]), float(raw["best_centroid"][1])),
        best_score=float(raw["best_score"]),
        length=float(raw["length"]),
        width=float(raw["width"]),
        heading=float(raw["heading"]),
        emb_sum=None if raw["emb_sum"] is None else np.asarray(raw["emb_sum"], dtype=np.float64),
        conf=float(raw["conf"]),
        first=int(raw["first"]),
        last=int(raw["last"]),
        count=int(raw["count"]),
        phrase=str(raw["phrase"]),
    )
    node.set_votes({Color(k).value: float(v) for k, v in raw["votes"].items()})
    node.color_mass = {Color(k).value: float(v) for k, v in raw.get("mass", {}).items()}
    return node


def view_to_networkx(view: SceneGraphView) -> nx.MultiDiGraph:
    """SceneGraphView → networkx MultiDiGraph (node attributes = the SceneNode fields)."""
    g = nx.MultiDiGraph(episode_id=view.episode_id)
    for n in view.nodes:
        g.add_node(n.id, **n.json_dict())
    for e in view.edges:
        g.add_edge(e.source, e.target, key=e.relation)
    return g


def view_from_networkx(g: nx.MultiDiGraph) -> SceneGraphView:
    """Inverse of :func:`view_to_networkx` (node order and edge order as in the graph)."""
    nodes = [SceneNode.model_validate({**attrs, "id": n}) for n, attrs in g.nodes(data=True)]
    edges = [SceneEdge(source=u, target=v, relation=str(k)) for u, v, k in g.edges(keys=True)]
    edges.sort(key=lambda e: (e.source, e.relation, e.target))
    counts: dict[str, int] = {layer.value: 0 for layer in Layer}
    for n in nodes:
        counts[n.layer.value] = counts.get(n.layer.value, 0) + 1
    counts["edges"] = len(edges)
    for e in edges:
        counts[f"edges.{e.relation}"] = counts.get(f"edges.{e.relation}", 0) + 1
    return SceneGraphView(
        episode_id=str(g.graph.get("episode_id", "graph")),
        nodes=nodes,
        edges=edges,
        counts=dict(sorted(counts.items(), key=lambda kv: (kv[0].startswith("edges"), kv[0]))),
    )
