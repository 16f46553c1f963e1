"""The query's fast paths answer as the exhaustive ones do, on random small graphs.

Neighbour searches go by the grid for ordinary objects and directly for the few large ones, and are
cached for the graph's version; a landmark's facade is computed once per query. None of it may
change an answer: the fast ``near_nodes`` equals a scan of every object, and a scored query gives
the same node, score, confidence, runner-up and trace as on a graph whose searches scan everything.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.nodes import ObjectNode
from services.memory.hsg.query import Context, QueryExecutor, near_nodes
from shared.schemas import Color, Detection, LandmarkCategory, ObjectClass, QueryRequest, QueryResult
from tests.unit.memory.helpers import box, car, landmark, priors
from tests.unit.memory.street import thing

ROADS = [
    landmark("Davey Road", box(0, 100, 200, 108), LandmarkCategory.ROAD, "TrafficRoad"),
    landmark("Kiln Lane", box(96, 0, 104, 200), LandmarkCategory.ROAD, "TrafficRoad"),
    landmark("Bell Stores", box(20, 120, 40, 135), LandmarkCategory.POI),
]
COLOURS = [Color.WHITE, Color.RED, Color.GRAY, Color.BLACK]

coord = st.floats(min_value=5.0, max_value=195.0, allow_nan=False)
houses = st.lists(st.tuples(coord, coord, st.sampled_from(COLOURS)), min_size=2, max_size=10)
cars = st.lists(st.tuples(coord, coord, st.sampled_from(COLOURS), st.booleans()), min_size=2, max_size=10)


def scene(hs: list[tuple[float, float, Color]], cs: list[tuple[float, float, Color, bool]]) -> list[Detection]:
    dets = [thing(ObjectClass.BUILDING, box(x - 4, y - 4, x + 4, y + 4), c) for x, y, c in hs]
    dets += [car(x, y, c, heading=0.0 if along else 1.5708) for x, y, c, along in cs]
    dets.append(thing(ObjectClass.ROAD, box(0, 100.5, 200, 107.5), None))  # a road seen as an object: large
    return dets


def build(dets: list[Detection]) -> SceneGraph:
    g = SceneGraph(priors(*ROADS, size=200.0))
    g.apply(dets, 0)
    return g


class ScanGraph(SceneGraph):
    """The same graph, every neighbour search a scan of all objects (the exhaustive reference)."""

    def objects_reaching(self, x: float, y: float, reach: float) -> list[ObjectNode]:
        return list(self.objects.values())

    def objects_within(self, x: float, y: float, r: float) -> Iterator[tuple[ObjectNode, float]]:
        for o in list(self.objects.values()):
            d = ((o.centroid[0] - x) ** 2 + (o.centroid[1] - y) ** 2) ** 0.5
            if d <= r:
                yield o, d


def scan_graph(dets: list[Detection]) -> ScanGraph:
    g = ScanGraph(priors(*ROADS, size=200.0))
    g.apply(dets, 0)
    return g


def name(n: str) -> dict[str, Any]:
    return {"method": "get_geonode_by_name", "args": [n]}


def children(*rels: str) -> dict[str, Any]:
    return {"method": "get_child_nodes", "kwargs": {"relation_type": list(rels)}}


def rel(relation: str, **kw: object) -> dict[str, Any]:
    return {"method": "filter_by_relation", "kwargs": {"relation": relation, **kw}}


CAR, BUILDING = {"method": "filter_by_class", "args": ["car"]}, {"method": "filter_by_class", "args": ["building"]}
RED = {"method": "filter_by_attribute", "args": ["color", "red"]}
CHAINS: list[list[dict[str, Any]]] = [
    [
        name("Davey Road"),
        children("adjacent_to", "contains"),
        CAR,
        RED,
        rel("near", object_class="building", color="white"),
    ],
    [
        name("Davey Road"),
        children("adjacent_to"),
        BUILDING,
        rel("fronts", landmark="Davey Road"),
        rel("adjacent_to", object_class="car", color="black"),
    ],
    [
        name("Bell Stores"),
        children("adjacent_to", "north_of", "east_of", "south_of", "west_of"),
        CAR,
        rel("in_front_of", landmark="Bell Stores"),
        rel("adjacent_to", object_class="building", color="gray"),
        {"method": "nearest_to", "args": ["Bell Stores"]},
    ],
]


def outcome(r: QueryResult) -> tuple[object, ...]:
    return (r.found, r.node_id, r.match_confidence, r.match_score, r.runner_up, r.trace_text)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(houses, cars, st.sampled_from([0.0, 5.0, 20.0]))
def test_near_nodes_equals_a_scan_of_every_object(hs, cs, r):
    g = build(scene(hs, cs))
    ctx = Context(g, g.rules, None)
    for n in g.objects.values():
        want = {o.id for o in g.objects.values() if o.id != n.id and float(shapely.distance(n.geom, o.geom)) <= r}
        want |= {lm.id for lm in g.landmark_nodes() if float(shapely.distance(n.geom, lm.geom)) <= r}
        assert near_nodes(ctx, n, r) == want
        assert near_nodes(ctx, n, r) == want  # and from the cache


@pytest.mark.parametrize("chain", CHAINS, ids=["near-colour", "fronts-adjacent", "in-front-nearest"])
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hs=houses, cs=cars)
def test_a_scored_query_answers_as_with_exhaustive_searches(chain, hs, cs):
    dets = scene(hs, cs)
    req = QueryRequest(chain=chain, relax=True)
    fast = QueryExecutor(build(dets)).run(req)
    slow = QueryExecutor(scan_graph(dets)).run(req)
    assert outcome(fast) == outcome(slow)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(houses, cars, st.sampled_from([0.0, 5.0, 20.0, 150.0]))
def test_buildings_near_equals_a_scan_of_every_building(hs, cs, r):
    g = build(scene(hs, cs))
    ctx = Context(g, g.rules, None)
    for geom in [n.geom for n in g.objects.values()] + [lm.geom for lm in g.landmark_nodes()]:
        want = {
            n.id
            for n in [*g.objects.values(), *g.landmark_nodes()]
            if n.object_class is ObjectClass.BUILDING and float(shapely.distance(geom, n.geom)) <= r
        }
        assert {n.id for n in ctx.buildings_near(geom, r)} == want


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(houses, cars, houses)
def test_what_is_kept_across_steps_answers_as_a_fresh_graph(first, more_cars, more_houses):
    """The buildings' derivations (front rows, their tree) outlive a step that adds only cars and are
    rebuilt when a building appears: each step's answer equals that of a graph queried only then."""
    steps = [scene(first, []), [car(x, y, c) for x, y, c, _ in more_cars], scene(more_houses, [])]
    req = QueryRequest(chain=CHAINS[1], relax=True)
    kept = SceneGraph(priors(*ROADS, size=200.0))
    for i, dets in enumerate(steps):
        kept.apply(dets, i)
        fresh = SceneGraph(priors(*ROADS, size=200.0))
        for j, earlier in enumerate(steps[: i + 1]):
            fresh.apply(earlier, j)
        assert outcome(QueryExecutor(kept).run(req)) == outcome(QueryExecutor(fresh).run(req))
