"""Rule edges on hand-built polygons, and every relation the graph creates is queryable."""

from __future__ import annotations

import pytest

from services.memory.hsg.graph import BLOCK_ID, SceneGraph
from services.memory.hsg.query import QueryExecutor
from shared.schemas import Color, EdgeRelation, LandmarkCategory, QueryRequest
from tests.unit.memory.helpers import box, car, landmark, priors, relations

BUILDING = landmark("Merton Hall", box(100, 100, 140, 130))
ROAD = landmark("Davey Road", box(0, 50, 400, 58), LandmarkCategory.ROAD, "TrafficRoad")
LOT = landmark("Police Lot", box(200, 200, 250, 240), LandmarkCategory.PARKING_LOT)
ANNEX = landmark("Annex", box(255, 200, 280, 240))
CAMPUS = landmark("Campus", box(180, 180, 300, 260), LandmarkCategory.OTHER)


def scene() -> SceneGraph:
    g = SceneGraph(priors(BUILDING, ROAD, LOT, ANNEX, CAMPUS))
    dets = [
        car(120, 115),  # car_0001 inside the building's outline
        car(150, 115),  # car_0002 beside its east side
        car(143, 133),  # car_0003 at its north-east corner
        car(120, 160),  # car_0004 north, 28 m off
        car(350, 350),  # car_0005 far from everything
        car(350, 65, heading=0.0),  # car_0006 beside the road, far east of its centroid
    ]
    g.apply(dets, 0)
    return g


def test_landmark_to_object_rules():
    g = scene()
    assert relations(g, "lm_0000", "car_0001") == {"contains"}
    assert relations(g, "lm_0000", "car_0002") == {"adjacent_to", "east_of"}
    assert relations(g, "lm_0000", "car_0003") == {"adjacent_to", "near_corner", "northeast_of"}
    assert relations(g, "lm_0000", "car_0004") == {"north_of"}
    assert not any(g.edges.sources("car_0005", r) for r in EdgeRelation)


def test_directions_are_taken_from_the_nearest_boundary_point_not_the_centroid():
    g = scene()
    # the road's centroid is (200, 54): from there the car is east; from the road it is north
    assert relations(g, "lm_0001", "car_0006") == {"adjacent_to", "north_of"}


def test_the_eight_directions_around_a_landmark():
    expect = {
        (170, 115): "east_of",
        (170, 160): "northeast_of",
        (120, 160): "north_of",
        (70, 160): "northwest_of",
        (70, 115): "west_of",
        (70, 70): "southwest_of",
        (120, 70): "south_of",
        (170, 70): "southeast_of",
    }
    g = SceneGraph(priors(BUILDING))
    g.apply([car(x, y) for x, y in expect], 0)
    got = {tuple(g.objects[f"car_{i + 1:04d}"].centroid): relations(g, "lm_0000", f"car_{i + 1:04d}") for i in range(8)}
    assert {k: v - {"adjacent_to"} for k, v in got.items()} == {k: {v} for k, v in expect.items()}


def test_block_and_landmark_hierarchy():
    g = scene()
    for lm in ("lm_0000", "lm_0001", "lm_0002", "lm_0003", "lm_0004"):
        assert relations(g, BLOCK_ID, lm) == {"contains"}
        assert relations(g, lm, BLOCK_ID) == {"part_of"}
    assert relations(g, "lm_0004", "lm_0002") == {"contains"}  # the campus contains the lot
    assert relations(g, "lm_0002", "lm_0003") == {"adjacent_to", "east_of"}  # the annex is east of the lot
    assert relations(g, "lm_0003", "lm_0002") == {"adjacent_to", "west_of"}


def test_object_to_object_adjacency_and_direction():
    g = SceneGraph(priors())
    g.apply([car(100, 100), car(102.7, 100), car(100, 107.5), car(130, 100)], 0)
    assert relations(g, "car_0001", "car_0002") == {"adjacent_to", "east_of", "same_row"}
    assert relations(g, "car_0002", "car_0001") == {"adjacent_to", "west_of", "same_row"}
    # nose to tail with a 2.9 m gap: one (parallel-parking) row, not "adjacent" (> 2 m)
    assert relations(g, "car_0001", "car_0003") == {"north_of", "same_row"}
    assert relations(g, "car_0003", "car_0001") == {"south_of", "same_row"}
    assert relations(g, "car_0001", "car_0004") == set()  # 30 m away


def test_a_parking_row_is_ordered_and_linked():
    g = SceneGraph(priors())
    xs = [40.0, 42.7, 45.4, 48.1, 50.8]
    g.apply([car(x, 300.0, Color.RED if i == 2 else Color.WHITE) for i, x in enumerate(reversed(xs))], 0)
    rows = {n.extras.get("row_id") for n in g.objects.values()}
    assert len(rows) == 1 and None not in rows
    order = sorted(g.objects.values(), key=lambda n: int(n.extras["row_index"]))
    assert [n.centroid[0] for n in order] == xs  # west → east
    assert all(n.extras["row_size"] == "5" for n in order)
    assert g.edges.per_relation[EdgeRelation.SAME_ROW] == 8  # a chain, both ways
    middle = order[2].id
    assert g.children([middle], [EdgeRelation.SAME_ROW]) == {n.id for n in order} - {middle}


def test_an_empty_bay_does_not_split_a_row_but_an_aisle_does():
    g = SceneGraph(priors())
    g.apply([car(40, 300), car(42.7, 300), car(48.1, 300), car(40, 320)], 0)  # a gap of one bay
    row = {n.id: n.extras.get("row_id") for n in g.objects.values()}
    assert row["car_0001"] == row["car_0002"] == row["car_0003"] is not None
    assert row["car_0004"] is None


def test_cars_facing_each_other_across_an_aisle():
    g = SceneGraph(priors())
    g.apply([car(40, 300), car(40, 311)], 0)
    assert "across_from" in relations(g, "car_0001", "car_0002")
    assert "across_from" in relations(g, "car_0002", "car_0001")


def test_moving_a_node_refreshes_its_edges():
    g = SceneGraph(priors(BUILDING))
    g.apply([car(160.0, 115, score=0.3)], 0)  # gap 19.1 m: adjacent to the building
    assert relations(g, "lm_0000", "car_0001") == {"adjacent_to", "east_of"}
    for step in range(1, 6):  # better sightings 1.5 m further east pull the estimate out of range
        g.apply([car(161.5, 115, score=0.95)], step)
    assert len(g.objects) == 1
    assert g.objects["car_0001"].centroid[0] - 0.9 - 140 > 20
    assert relations(g, "lm_0000", "car_0001") == {"east_of"}


def _edge_scene() -> SceneGraph:
    g = SceneGraph(priors(BUILDING, ROAD, LOT, ANNEX, CAMPUS))
    ring = [(170, 115), (170, 160), (120, 160), (70, 160), (70, 115), (70, 70), (120, 70), (170, 70)]
    g.apply(
        [car(x, y) for x, y in ring] + [car(120, 115), car(143, 133), car(40, 300), car(42.7, 300), car(40, 311)], 0
    )
    return g


@pytest.mark.parametrize("rel", list(EdgeRelation), ids=lambda r: r.value)
def test_every_created_relation_is_queryable(rel):
    g = _edge_scene()
    assert g.edges.per_relation[rel] > 0, f"{rel.value} is never created"
    source = min((u for u, _, r in g.edges if r is rel and u != BLOCK_ID), key=lambda u: g.node(u).order_key)
    expected = g.children([source], [rel])
    src = g.node(source)
    if src.name:
        chain = [{"method": "get_geonode_by_name", "args": [src.name]}]
    else:
        chain = [{"method": "filter_by_class", "args": [src.object_class.value]}]
    chain.append({"method": "get_child_nodes", "kwargs": {"relation_type": rel.value}})
    result = QueryExecutor(g).run(QueryRequest(chain=chain, relax=False))
    assert result.trace[-1].count >= len(expected) > 0
    if rel is EdgeRelation.PART_OF:  # the block: a valid step result, never an answer (it is the whole map)
        assert not result.found and expected == {BLOCK_ID}
    else:
        assert result.found and expected <= set(result.candidates)
