"""A count from a corner runs along the rows that start at it: a row whose first house stands far
beyond the corner (a park fills that corner) is not counted from it.

Elm Way runs east–west and Oak Road crosses it. East of the crossing, five houses line Elm Way's
north side from the corner; on its south side a park fills the first 110 m, then five houses follow
(or, in the second graph, the south row also starts at the corner).
"""

from __future__ import annotations

import pytest

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from services.memory.hsg.query.steps_ordinal import ROW_START_SLACK_M
from shared.geometry import Point2D
from shared.schemas import BoundsModel, Color, GeoPriors, Landmark, LandmarkCategory, ObjectClass, QueryRequest
from tests.unit.memory.street import box, car, node_at, thing

NORTH_START_X, PARK_M = 112.0, 110.0


def _graph(south_start_x: float, north_start_x: float = NORTH_START_X, blob: bool = False) -> SceneGraph:
    lms = [
        Landmark(name="Elm Way", category=LandmarkCategory.ROAD, polygon=[Point2D(*p) for p in box(0, 100, 400, 108)]),
        Landmark(name="Oak Road", category=LandmarkCategory.ROAD, polygon=[Point2D(*p) for p in box(100, 0, 108, 400)]),
    ]
    g = SceneGraph(
        GeoPriors(
            map_name="cross",
            bounds=BoundsModel(x_min=0, y_min=0, x_max=400, y_max=400),
            ground_level=0.0,
            landmarks=lms,
        )
    )
    dets = []
    for k in range(5):
        x0 = north_start_x + 11.0 * k
        dets.append(thing(ObjectClass.BUILDING, box(x0, 116, x0 + 9, 125), Color.RED))
        s0 = south_start_x + 11.0 * k
        dets.append(thing(ObjectClass.BUILDING, box(s0, 83, s0 + 9, 92), Color.RED))
    if blob:  # a paved corner plot taken for one big roof, next to Oak Road and well off the south row
        dets.append(thing(ObjectClass.BUILDING, box(110, 60, 140, 96), Color.GRAY))
    g.apply(dets, 0)
    return g


def _second_from_oak_road(g: SceneGraph) -> set[str]:
    chain = [
        {"method": "get_geonode_by_name", "args": ["Elm Way"]},
        {"method": "get_child_nodes", "kwargs": {"relation_type": ["adjacent_to", "contains"]}},
        {"method": "filter_by_class", "args": ["building"]},
        {"method": "select_ordinal", "kwargs": {"position": 2, "from_landmark": "Oak Road", "along": "Elm Way"}},
    ]
    return set(QueryExecutor(g).run(QueryRequest(chain=chain, relax=False)).candidates)


def _house(g: SceneGraph, x0: float, north: bool) -> str:
    return node_at(g, x0 + 4.5 + 11.0, 120.5 if north else 87.5, ObjectClass.BUILDING)


def test_a_row_that_starts_beyond_a_park_at_the_corner_is_not_counted_from_it():
    assert PARK_M > ROW_START_SLACK_M
    g = _graph(NORTH_START_X + PARK_M)
    assert _second_from_oak_road(g) == {_house(g, NORTH_START_X, north=True)}


@pytest.mark.parametrize("setback", [0.0, 6.0])
def test_rows_that_both_start_at_the_corner_are_both_counted(setback: float):
    g = _graph(NORTH_START_X + setback)
    assert _second_from_oak_road(g) == {
        _house(g, NORTH_START_X, north=True),
        _house(g, NORTH_START_X + setback, north=False),
    }


def test_the_middle_of_a_line_is_counted_along_it_whatever_side_is_named():
    """Five cars in a north–south line: the middle one is the third by y, even counted "from the left"."""
    g = SceneGraph(
        GeoPriors(map_name="line", bounds=BoundsModel(x_min=0, y_min=0, x_max=100, y_max=100), ground_level=0.0)
    )
    g.apply([car(50.0 + 0.3 * (k % 2), 20.0 + 6.0 * k, Color.WHITE, heading=0.0) for k in range(5)], 0)
    chain = [
        {"method": "filter_by_class", "args": ["car"]},
        {"method": "select_ordinal", "args": ["middle", "left", "object"]},
    ]
    got = QueryExecutor(g).run(QueryRequest(chain=chain, relax=False)).candidates
    assert got == [node_at(g, 50.0, 32.0, ObjectClass.CAR)]


def test_a_piece_the_count_leaves_out_does_not_move_where_a_row_starts():
    """Both rows start 62 m along Elm Way from Oak Road (gardens fill the corners). On the south side a
    30 m outline stands at the corner, 10 m farther back than the houses: the count leaves it out as
    off the row, so it is not where the south row starts, and the north row, which starts as near
    the corner as the south row's houses, is still counted from Oak Road."""
    start = 170.0
    g = _graph(start, north_start_x=start, blob=True)
    assert _second_from_oak_road(g) == {_house(g, start, north=True), _house(g, start, north=False)}
