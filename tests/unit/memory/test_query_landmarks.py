"""The query steps that relate candidates to named landmarks, counts from a landmark, rows, ownership.

All on the hand-built street of :mod:`tests.unit.memory.street` (perfect detections): the front row
of a road, a count from the corner road split by side, the colour check that widens the count, rows
told apart across the cars' headings, the junction of two roads, across the road, in front of and
behind a facade, sides of compact and line-like landmarks, the car a house owns, what a lot contains.
"""

from __future__ import annotations

from typing import Any

import pytest
from pydantic import ValidationError

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from shared.schemas import Color, EdgeRelation, ObjectClass, QueryRequest, QueryResult
from shared.schemas.query import ChainError, FilterByRelation, SelectOrdinal, bind_chain, parse_chain
from tests.unit.memory.street import house, node_at, street


@pytest.fixture(scope="module")
def g() -> SceneGraph:
    return street()


def run(g: SceneGraph, chain: list[dict[str, Any]], **kw: object) -> QueryResult:
    return QueryExecutor(g).run(QueryRequest(chain=chain, **kw))


def name(n: str) -> dict[str, Any]:
    return {"method": "get_geonode_by_name", "args": [n]}


def children(*rels: str, **kw: object) -> dict[str, Any]:
    return {"method": "get_child_nodes", "kwargs": {"relation_type": list(rels), **kw}}


def cls(c: str) -> dict[str, Any]:
    return {"method": "filter_by_class", "args": [c]}


def colour(c: str) -> dict[str, Any]:
    return {"method": "filter_by_attribute", "args": ["color", c]}


def rel(relation: str, **kw: object) -> dict[str, Any]:
    return {"method": "filter_by_relation", "kwargs": {"relation": relation, **kw}}


def ordinal(**kw: object) -> dict[str, Any]:
    return {"method": "select_ordinal", "kwargs": kw}


def nearest(n: str, **kw: object) -> dict[str, Any]:
    return {"method": "nearest_to", "args": [n], "kwargs": kw}


PORTLAND_HOUSES = [name("Portland Lane"), children("adjacent_to", "contains"), cls("building")]


# --- the language ----------------------------------------------------------------------------


def test_the_new_arguments_are_validated_and_old_chains_still_bind():
    old = [{"method": "select_ordinal", "args": [2, "left", "row"]}, {"method": "nearest_to", "args": ["uav"]}]
    assert len(bind_chain(parse_chain(old))) == 2
    with pytest.raises(ValidationError, match="needs a landmark"):
        FilterByRelation(relation="fronts")
    with pytest.raises(ValidationError, match="needs other_landmark or object_class"):
        FilterByRelation(relation="between", landmark="X")
    assert FilterByRelation(relation="between", landmark="X", object_class="car").object_class == "car"
    with pytest.raises(ValidationError, match="takes no landmark"):
        FilterByRelation(relation="with", landmark="X", object_class="car")
    with pytest.raises(ValidationError, match="needs from_landmark"):
        SelectOrdinal(position=2, along="X")
    with pytest.raises(ChainError) as exc:
        bind_chain(parse_chain([{"method": "select_ordinal", "kwargs": {"position": 2, "from_corner": "X"}}]))
    assert exc.value.step == 0 and "from_corner" in exc.value.reason
    with pytest.raises(ChainError):
        bind_chain(parse_chain([{"method": "filter_by_relation", "kwargs": {"relation": "owns", "landmark": "X"}}]))


# --- fronting a road, counting from a corner -------------------------------------------------------


def test_the_front_row_of_a_road_leaves_out_the_shed_and_what_is_beyond_reach(g):
    r = run(g, [*PORTLAND_HOUSES, rel("fronts", landmark="Portland Lane")], relax=False)
    houses = {house(g, k, north) for k in range(8) for north in (True, False)}
    assert houses <= set(r.candidates)
    assert node_at(g, 131.2, 128.0, ObjectClass.BUILDING) not in r.candidates  # the shed behind house 1
    assert node_at(g, 120.5, 144.5, ObjectClass.BUILDING) not in r.candidates  # fronts Calthorpe Place


def test_the_corner_house_fronts_its_own_road_not_the_side_street(g):
    chain = [
        name("Calthorpe Place"),
        children("adjacent_to"),
        cls("building"),
        rel("fronts", landmark="Calthorpe Place"),
    ]
    r = run(g, chain, relax=False)
    assert house(g, 0) not in r.candidates and house(g, 0, north=False) not in r.candidates
    assert node_at(g, 120.5, 144.5, ObjectClass.BUILDING) in r.candidates


def test_a_count_from_a_landmark_is_made_on_each_side_of_the_road(g):
    chain = [*PORTLAND_HOUSES, rel("fronts", landmark="Portland Lane")]
    chain.append(ordinal(position=3, from_landmark="Calthorpe Place", along="Portland Lane"))
    r = run(g, chain, relax=False)
    assert set(r.candidates) == {house(g, 2), house(g, 2, north=False)}


def test_a_colour_check_after_a_count_widens_the_count_first(g):
    """North house 3 is gray; no brown house is 4th on either side, but the 3rd on the north is brown."""
    chain = [*PORTLAND_HOUSES, rel("fronts", landmark="Portland Lane")]
    chain += [ordinal(position=4, from_landmark="Calthorpe Place", along="Portland Lane"), colour("brown")]
    r = run(g, chain)
    assert r.node_id == house(g, 2)
    # Scored: the count's own step carries the widening (one either side); the colour then holds.
    count, check = r.trace[-2], r.trace[-1]
    assert count.fallback and count.note == "position 4 → one either side"
    assert count.evidence[house(g, 2)] == 0.5 and not check.fallback


# --- rows, corners, across, in front, sides ---------------------------------------------------------


def test_rows_are_told_apart_across_the_cars_headings(g):
    lot = [name("Great Barr Car Park"), children("contains", "adjacent_to", include_self=True), cls("parking_lot")]
    lot += [nearest("Great Barr Car Park"), children("contains"), cls("car")]
    top = run(g, [*lot, ordinal(position=1, from_side="north", unit="row")], relax=False)
    assert {round(g.node(i).centroid[1], 1) for i in top.candidates} == {232.5}
    second = run(g, [*lot, ordinal(position=2, from_side="top", unit="row")], relax=False)
    assert {round(g.node(i).centroid[1], 1) for i in second.candidates} == {227.5}  # back to back: its own row
    last = run(g, [*lot, ordinal(position="last", from_side="north", unit="row")], relax=False)
    assert {round(g.node(i).centroid[1], 1) for i in last.candidates} == {216.0}


def test_the_lot_hop_keeps_the_anchor_when_it_is_a_lot(g):
    r = run(g, [name("Great Barr Car Park"), children("contains", include_self=True), cls("parking_lot")], relax=False)
    assert "lm_0004" in r.candidates  # the named lot itself, beside the lot object perception saw


def test_a_lot_object_contains_its_cars(g):
    lot = node_at(g, 180.0, 220.0, ObjectClass.PARKING_LOT)
    cars = g.children([lot], [EdgeRelation.CONTAINS])
    assert len(cars) == 18 and all(g.node(c).object_class is ObjectClass.CAR for c in cars)


def test_nearest_to_the_junction_of_two_roads(g):
    red = [name("Portland Lane"), children("adjacent_to"), cls("car"), colour("red")]
    assert run(g, [*red, nearest("Portland Lane", other="Priory Avenue")]).node_id == node_at(
        g, 328.5, 112.5, ObjectClass.CAR
    )
    assert run(g, [*red, nearest("Portland Lane", other="Calthorpe Place")]).node_id == node_at(
        g, 113.5, 112.5, ObjectClass.CAR
    )


def test_across_the_road_from_a_landmark(g):
    r = run(g, [name("One Stop"), children("across_from"), cls("building"), colour("red")], relax=False)
    assert node_at(g, 72.0, 87.0, ObjectClass.BUILDING) in r.candidates
    assert node_at(g, 46.0, 121.0, ObjectClass.BUILDING) not in r.candidates  # same side, next door


def test_in_front_of_a_building_is_its_road_side(g):
    around = [name("One Stop"), children("adjacent_to", "south_of", "north_of", "west_of", "east_of"), cls("car")]
    front = run(g, [*around, rel("in_front_of", landmark="One Stop")], relax=False)
    assert node_at(g, 97.0, 104.0, ObjectClass.CAR) not in front.candidates  # past its end
    assert not run(g, [*around, rel("behind", landmark="One Stop")], relax=False).found


def test_sides_of_a_compact_landmark_and_of_a_road(g):
    cars = [name("Portland Lane"), children("contains"), cls("car"), colour("red")]
    east = run(g, [*cars, rel("east_of", landmark="One Stop")], relax=False)
    assert node_at(g, 97.0, 104.0, ObjectClass.CAR) in east.candidates
    assert node_at(g, 40.0, 104.0, ObjectClass.CAR) not in east.candidates
    south = run(g, [*PORTLAND_HOUSES, rel("south_of", landmark="Portland Lane")], relax=False)
    assert house(g, 7, north=False) in south.candidates and house(g, 7) not in south.candidates


def test_a_house_owns_the_car_straight_in_front_of_it_not_the_nearest(g):
    white = [*PORTLAND_HOUSES, colour("white")]
    r = run(g, [*white, rel("with", object_class="vehicle", color="white")], relax=False)
    assert r.candidates == [house(g, 4)]  # south house 0 is nearer to a white car, which faces house 1


# --- relaxation that keeps the target class --------------------------------------------------------


def test_a_class_that_is_nowhere_falls_back_to_the_anchor_not_to_another_class(g):
    r = run(g, [name("One Stop"), children("adjacent_to"), cls("tree_vegetation")])
    assert r.found and r.node_layer == "landmark"
    assert r.trace[2].note == "constraint dropped (landmarks only)"


def test_next_to_widens_the_distance_before_the_neighbour_colour(g):
    chain = [name("Portland Lane"), children("adjacent_to"), cls("car"), colour("silver")]
    chain.append(rel("adjacent_to", object_class="van_truck", color=Color.WHITE.value))
    r = run(g, chain)
    assert r.node_id == node_at(g, 146.0, 112.5, ObjectClass.CAR)
    assert r.trace[-1].note == "adjacent_to → within 5 m"


# --- through the HTTP API --------------------------------------------------------------------------


def test_the_new_arguments_travel_through_the_memory_api(tmp_path):
    from fastapi.testclient import TestClient

    from services.memory.app import create_app
    from shared.geometry import Pose4D
    from shared.schemas import DetectionBatch
    from shared.schemas.memory import MemoryEpisodeInit
    from shared.settings import MemorySettings
    from tests.unit.memory.street import detections, priors

    init = MemoryEpisodeInit(priors=priors())
    body = DetectionBatch(
        episode_id="e1", step=0, pose=Pose4D(200, 150, 50, 0), ground_level=0.0, image_size=512, detections=detections()
    )
    chain = [*PORTLAND_HOUSES, rel("fronts", landmark="Portland Lane")]
    chain += [ordinal(position=6, from_landmark="Calthorpe Place", along="Portland Lane"), colour("brown")]
    with TestClient(create_app(MemorySettings(data_dir=tmp_path), use_bus=False)) as c:
        assert c.post("/v1/episodes/e1", json=init.json_dict()).status_code == 201
        r = c.post("/v1/episodes/e1/detections", content=body.to_bytes(), headers={"content-type": "application/json"})
        assert r.status_code == 200
        r = c.post("/v1/episodes/e1/query", json={"chain": chain, "relax": False})
        assert r.status_code == 200 and r.json()["found"] and r.json()["position"] == [171.5, 120.5]  # north house 5
        bad = [*PORTLAND_HOUSES, rel("fronts")]
        r = c.post("/v1/episodes/e1/query", json={"chain": bad})
        assert r.status_code == 422 and r.json()["error"]["details"]["step"] == 3


# --- counting on what perception saw ------------------------------------------------------------------


def test_a_count_survives_a_split_roof_a_driveway_taken_for_a_roof_and_a_missed_house():
    """North row, as a detector sees it: house 1 missed, house 2's roof in two pieces, a car in house 4's
    driveway taken for a small roof, a paved yard in front of house 5 taken for a roof: the 7th is still
    north house 6, and house 5 still fronts the road."""
    from services.memory.hsg.graph import SceneGraph as Graph
    from tests.unit.memory.street import box, detections, house_x, priors, thing

    noisy = [d for d in detections() if not (d.label is ObjectClass.BUILDING and d.centroid.y == 120.5)]
    for k, roof in enumerate([Color.GRAY, None, Color.BROWN, Color.GRAY, Color.WHITE, Color.BROWN, Color.RED]):
        if roof is None:
            continue
        x0, x1 = house_x(k)
        if k == 2:
            noisy += [thing(ObjectClass.BUILDING, box(x0, 116, x0 + 5.5, 125), roof)]
            noisy += [thing(ObjectClass.BUILDING, box(x0 + 5.5, 116, x1, 125), roof)]
        else:
            noisy.append(thing(ObjectClass.BUILDING, box(x0, 116, x1, 125), roof))
    x0, _ = house_x(4)
    noisy.append(thing(ObjectClass.BUILDING, box(x0 + 1, 110.5, x0 + 3, 114.5), Color.DARK_BLUE))  # a car
    x0, x1 = house_x(5)
    noisy.append(thing(ObjectClass.BUILDING, box(x0 + 1.5, 110.2, x1 - 1.5, 115.5), Color.SILVER))  # a yard
    g = Graph(priors())
    g.apply(noisy, 0)
    x0, x1 = house_x(6)
    seventh = node_at(g, (x0 + x1) / 2, 120.5, ObjectClass.BUILDING)
    front = run(g, [*PORTLAND_HOUSES, rel("fronts", landmark="Portland Lane")], relax=False)
    x0, x1 = house_x(5)
    assert node_at(g, (x0 + x1) / 2, 120.5, ObjectClass.BUILDING) in front.candidates
    chain = [*PORTLAND_HOUSES, rel("north_of", landmark="Portland Lane"), rel("fronts", landmark="Portland Lane")]
    chain.append(ordinal(position=7, from_landmark="Calthorpe Place", along="Portland Lane"))
    r = run(g, chain, relax=False)
    assert seventh in r.candidates


def test_asphalt_taken_for_a_roof_is_dropped_where_the_map_has_a_road():
    """A 'building' along Portland Lane (asphalt the detector took for a roof) would grow along the
    whole road and hide every house behind it; the priors say no building stands there."""
    from services.memory.hsg.graph import SceneGraph as Graph
    from tests.unit.memory.street import box, detections, priors, thing

    g = Graph(priors())
    asphalt = thing(ObjectClass.BUILDING, box(115, 99, 215, 109), Color.GRAY)
    house_beside = thing(ObjectClass.BUILDING, box(230, 106, 239, 115), Color.RED)  # 2 of its 9 m on the road
    stats = g.apply([*detections(), asphalt, house_beside], 0)
    assert stats.on_road == 1
    assert not any(n.length > 50 for n in g.objects.values() if n.object_class is ObjectClass.BUILDING)
    assert node_at(g, 234.5, 110.5, ObjectClass.BUILDING)


def test_a_roof_across_a_road_is_the_road_and_its_rows_run_together():
    from services.memory.hsg.graph import SceneGraph as Graph
    from tests.unit.memory.street import box, priors, thing

    g = Graph(priors())
    across = thing(ObjectClass.BUILDING, box(150, 80, 250, 128), Color.GRAY)  # 8 of its 48 m are road
    stats = g.apply([across], 0)
    assert stats.on_road == 1 and not g.objects


def test_a_colour_read_in_a_good_share_of_the_frames_is_one_of_the_objects_colours():
    """Seen 3 times as silver and twice as gray, the car is "the gray car" too; once in 5 frames is noise."""
    from services.memory.hsg.graph import SceneGraph as Graph
    from tests.unit.memory.street import car, priors

    g = Graph(priors())
    for step, seen in enumerate([Color.SILVER, Color.GRAY, Color.SILVER, Color.GRAY, Color.SILVER]):
        g.apply([car(250.0, 104.0, seen, heading=0.0), car(290.0, 104.0, Color.WHITE if step else Color.RED)], step)
    chain = [name("Portland Lane"), children("contains"), cls("car")]
    assert len(run(g, [*chain, colour("gray")], relax=False).candidates) == 1
    assert len(run(g, [*chain, colour("silver")], relax=False).candidates) == 1
    assert run(g, [*chain, colour("red")], relax=False).candidates == []
