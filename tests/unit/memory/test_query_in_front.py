"""``filter_by_relation(in_front_of, object_class=…)``: in front of an unnamed object (a house).

On the hand-built street of :mod:`tests.unit.memory.street`: north-side houses face Portland Lane
(south), so what is in front of one lies between its facade and the road's centre line, opposite it.
"""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from shared.schemas import ObjectClass, QueryRequest, QueryResult
from shared.schemas.query import FilterByRelation
from tests.unit.memory.street import node_at, street

VEHICLES = [
    {"method": "get_geonode_by_name", "args": ["Portland Lane"]},
    {"method": "get_child_nodes", "kwargs": {"relation_type": ["contains", "adjacent_to"]}},
    {"method": "filter_by_class", "args": ["vehicle"]},
]


@pytest.fixture(scope="module")
def g() -> SceneGraph:
    return street()


def in_front_of(g: SceneGraph, relax: bool = False, **kw: object) -> QueryResult:
    step = {"method": "filter_by_relation", "kwargs": {"relation": "in_front_of", **kw}}
    return QueryExecutor(g).run(QueryRequest(chain=[*VEHICLES, step], relax=relax))


def test_the_car_on_the_drive_of_the_white_roofed_house_is_in_front_of_it(g):
    r = in_front_of(g, object_class="building", color="white")
    assert node_at(g, 157.5, 112.5, ObjectClass.CAR) in r.candidates  # north house 4's drive


def test_a_car_near_the_end_of_one_facade_is_in_front_of_the_house_it_stands_before(g):
    white = in_front_of(g, object_class="building", color="white").candidates
    # 2 m past the end of south house 0 (white), squarely before south house 1 (gray)
    assert node_at(g, 123.2, 96.5, ObjectClass.CAR) not in white
    gray = in_front_of(g, object_class="building", color="gray").candidates
    assert node_at(g, 123.2, 96.5, ObjectClass.CAR) in gray


def test_a_van_at_the_kerb_on_the_near_half_of_the_road_is_still_in_front(g):
    gray = in_front_of(g, object_class="building", color="gray").candidates
    assert node_at(g, 146.0, 106.5, ObjectClass.VAN_TRUCK) in gray  # before north house 3
    assert node_at(g, 146.0, 112.5, ObjectClass.CAR) in gray  # and the car on its drive


def test_across_the_road_is_not_in_front(g):
    red = in_front_of(g, object_class="building", color="red").candidates
    # north house 1 (red roof) is across Portland Lane from the white car before south house 1
    assert node_at(g, 123.2, 96.5, ObjectClass.CAR) not in red


def test_a_house_faces_its_nearest_road_and_near_is_the_looser_reading(g):
    # the black house by Priory Avenue faces it (east), so the car on its Portland Lane side is beside it
    assert not in_front_of(g, object_class="building", color="black").found
    r = in_front_of(g, relax=True, object_class="building", color="black")
    assert r.candidates == [node_at(g, 328.5, 112.5, ObjectClass.CAR)]
    assert r.trace[-1].note.startswith("in_front_of → near")  # before the colour is doubted


def test_in_front_of_needs_a_landmark_or_an_object_class():
    with pytest.raises(ValidationError, match="needs a landmark or an object_class"):
        FilterByRelation(relation="in_front_of")
    assert FilterByRelation(relation="in_front_of", object_class="building").landmark is None
