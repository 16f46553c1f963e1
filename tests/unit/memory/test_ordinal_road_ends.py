"""``select_ordinal`` with ``from_side="end"`` / ``"corner"``: a count along a road's centre line from
its dead end or from where another road meets it, each side of the road apart.

A hand-built T: Main Road runs east–west; Birch Close leaves it northwards and ends in a dead end.
Eight houses stand on each side of Birch Close (red roofs west, gray east), one more faces its dead
end head-on (blue), and three white-roofed houses stand south of Main Road on each side of the
junction. Every object is a perfect detection.
"""

from __future__ import annotations

from typing import Any

import pytest

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from shared.geometry import Point2D
from shared.schemas import BoundsModel, Color, GeoPriors, Landmark, LandmarkCategory, ObjectClass, QueryRequest
from tests.unit.memory.street import box, node_at, thing

CLOSE_END_Y = 170.0  # Birch Close runs from Main Road (y 50–58) north to here, x 100–108
ROW = 8
WEST_X, EAST_X = (88.0, 97.0), (111.0, 120.0)
MAIN_SOUTH_X = (60.0, 71.0, 82.0, 112.0, 123.0, 134.0)  # 9 m houses south of Main Road


def _row_y(k: int) -> tuple[float, float]:
    """The k-th house (0-based) up Birch Close from Main Road: 9 m deep, 2 m apart."""
    y0 = 70.0 + 11.0 * k
    return y0, y0 + 9.0


def _graph() -> SceneGraph:
    lms = [
        Landmark(name="Main Road", category=LandmarkCategory.ROAD, polygon=[Point2D(*p) for p in box(0, 50, 300, 58)]),
        Landmark(
            name="Birch Close",
            category=LandmarkCategory.ROAD,
            polygon=[Point2D(*p) for p in box(100, 54, 108, CLOSE_END_Y)],
        ),
    ]
    g = SceneGraph(
        GeoPriors(
            map_name="tee", bounds=BoundsModel(x_min=0, y_min=0, x_max=300, y_max=300), ground_level=0.0, landmarks=lms
        )
    )
    dets = []
    for k in range(ROW):
        y0, y1 = _row_y(k)
        dets.append(thing(ObjectClass.BUILDING, box(WEST_X[0], y0, WEST_X[1], y1), Color.RED))
        dets.append(thing(ObjectClass.BUILDING, box(EAST_X[0], y0, EAST_X[1], y1), Color.GRAY))
    dets.append(thing(ObjectClass.BUILDING, box(99.5, CLOSE_END_Y + 4, 108.5, CLOSE_END_Y + 13), Color.BLUE))
    for x0 in MAIN_SOUTH_X:
        dets.append(thing(ObjectClass.BUILDING, box(x0, 32, x0 + 9, 41), Color.WHITE))
    g.apply(dets, 0)
    return g


@pytest.fixture(scope="module")
def g() -> SceneGraph:
    return _graph()


def _house(g: SceneGraph, k: int, west: bool) -> str:
    x0, x1 = WEST_X if west else EAST_X
    y0, y1 = _row_y(k)
    return node_at(g, (x0 + x1) / 2, (y0 + y1) / 2, ObjectClass.BUILDING)


def _head_on(g: SceneGraph) -> str:
    return node_at(g, 104.0, CLOSE_END_Y + 8.5, ObjectClass.BUILDING)


def _main(g: SceneGraph, x0: float) -> str:
    return node_at(g, x0 + 4.5, 36.5, ObjectClass.BUILDING)


def _count(g: SceneGraph, road: str, position: int | str, side: str, colour: Color | None = None) -> set[str]:
    chain: list[dict[str, Any]] = [
        {"method": "get_geonode_by_name", "args": [road]},
        {"method": "get_child_nodes", "kwargs": {"relation_type": ["adjacent_to", "contains"]}},
        {"method": "filter_by_class", "args": ["building"]},
    ]
    if colour is not None:
        chain.append({"method": "filter_by_attribute", "args": ["color", colour.value]})
    chain.append({"method": "select_ordinal", "kwargs": {"position": position, "from_side": side, "along": road}})
    return set(QueryExecutor(g).run(QueryRequest(chain=chain, relax=False)).candidates)


def test_from_the_corner_the_first_house_on_each_side_is_the_one_by_the_junction(g):
    assert _count(g, "Birch Close", 1, "corner") == {_house(g, 0, True), _house(g, 0, False)}
    assert _count(g, "Birch Close", 3, "corner") == {_house(g, 2, True), _house(g, 2, False)}


def test_from_the_end_the_count_starts_at_the_dead_end_not_at_the_junction(g):
    assert _count(g, "Birch Close", 1, "end", Color.RED) == {_house(g, ROW - 1, True)}
    assert _count(g, "Birch Close", 2, "end", Color.GRAY) == {_house(g, ROW - 2, False)}


def test_a_house_facing_the_dead_end_head_on_is_the_last_house_of_both_sides(g):
    assert _count(g, "Birch Close", 1, "end") == {_head_on(g)}
    assert _count(g, "Birch Close", 2, "end") == {_house(g, ROW - 1, True), _house(g, ROW - 1, False)}


def test_last_from_the_corner_is_first_from_the_end(g):
    assert _count(g, "Birch Close", "last", "corner", Color.RED) == _count(g, "Birch Close", 1, "end", Color.RED)


def test_from_a_corner_in_the_middle_of_a_road_the_count_runs_both_ways(g):
    near = {_main(g, 82.0), _main(g, 112.0)}
    assert _count(g, "Main Road", 1, "corner", Color.WHITE) == near
    assert _count(g, "Main Road", 3, "corner", Color.WHITE) == {_main(g, 60.0), _main(g, 134.0)}


def test_a_road_not_on_the_map_counts_nothing(g):
    assert _count(g, "Nowhere Lane", 1, "end") == set()
