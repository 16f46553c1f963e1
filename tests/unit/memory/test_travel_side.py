"""``select_ordinal`` with ``travel_side``: the count on the traveller's hand, along a road, away from
the junction with ``from_landmark`` (left = 90° anticlockwise of the direction of travel).

A straight road (the street of :mod:`tests.unit.memory.street`, counted from Calthorpe Place going
east and from Priory Avenue going west) and a curved one (a crescent, half a circle bulging north,
joined at each end by a road, counted from either end), both hands; and the centre line recovered
from the road polygons.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import shapely

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from services.memory.hsg.spine import junction_span, place, spine
from shared.geometry import Point2D
from shared.schemas import BoundsModel, Color, GeoPriors, Landmark, LandmarkCategory, ObjectClass, QueryRequest
from tests.unit.memory.street import box, house, node_at, street, thing

#: The crescent: centre line on a circle of this radius about CENTRE, from the west end (180°) to the
#: east end (0°) over the top; 8 m wide. Houses (8 m squares) stand 10 m outside and inside it.
CENTRE = (200.0, 100.0)
RADIUS = 100.0
OUTER, INNER = RADIUS + 10.0, RADIUS - 10.0
HOUSE_GAP_M = 12.0  # centre to centre along the row
HOUSES = 5
FIRST_M = 14.0  # the first house's centre, along its row from the end of the crescent


def _query(g: SceneGraph, road: str, origin: str, position: int, hand: str | None) -> list[str]:
    chain: list[dict[str, Any]] = [
        {"method": "get_geonode_by_name", "args": [road]},
        {"method": "get_child_nodes", "kwargs": {"relation_type": ["adjacent_to", "contains"]}},
        {"method": "filter_by_class", "args": ["building"]},
    ]
    kw: dict[str, Any] = {"position": position, "from_landmark": origin, "along": road}
    if hand is not None:
        kw["travel_side"] = hand
    chain.append({"method": "select_ordinal", "kwargs": kw})
    r = QueryExecutor(g).run(QueryRequest(chain=chain, relax=False))
    return list(r.candidates)


# --- a straight road ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def g() -> SceneGraph:
    return street()


def test_going_east_from_calthorpe_place_left_is_north_and_right_is_south(g):
    both = _query(g, "Portland Lane", "Calthorpe Place", 3, None)
    assert {house(g, 2), house(g, 2, north=False)} <= set(both)
    assert _query(g, "Portland Lane", "Calthorpe Place", 3, "left") == [house(g, 2)]
    assert _query(g, "Portland Lane", "Calthorpe Place", 3, "right") == [house(g, 2, north=False)]


def test_going_west_from_priory_avenue_the_hands_swap(g):
    priory_house = node_at(g, 331.5, 120.5, ObjectClass.BUILDING)  # north of the road by Priory Avenue
    assert _query(g, "Portland Lane", "Priory Avenue", 1, "right") == [priory_house]
    assert _query(g, "Portland Lane", "Priory Avenue", 1, "left") == [house(g, 7, north=False)]
    assert _query(g, "Portland Lane", "Priory Avenue", 2, "right") == [house(g, 7)]


def test_a_hand_on_a_road_that_is_not_on_the_map_finds_nothing(g):
    assert _query(g, "Nowhere Road", "Calthorpe Place", 1, "left") == []


# --- a curved road -----------------------------------------------------------------------------


def _at(radius: float, theta: float) -> tuple[float, float]:
    return CENTRE[0] + radius * math.cos(theta), CENTRE[1] + radius * math.sin(theta)


def _square(c: tuple[float, float], theta: float, half: float = 4.0) -> list[tuple[float, float]]:
    u, v = np.array([-math.sin(theta), math.cos(theta)]), np.array([math.cos(theta), math.sin(theta)])
    return [
        tuple(float(x) for x in np.asarray(c) + half * (a * u + b * v)) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))
    ]


def _angles(radius: float, from_west: bool) -> list[float]:
    """The angles of the row's houses at ``radius``, the first FIRST_M along it from the given end."""
    out = [(FIRST_M + HOUSE_GAP_M * k) / radius for k in range(HOUSES)]
    return [math.pi - a for a in out] if from_west else out


def crescent() -> SceneGraph:
    arc = [_at(RADIUS, t) for t in np.linspace(math.pi, 0.0, 60)]
    road = shapely.LineString(arc).buffer(4.0, cap_style="flat")
    lms = [
        Landmark(
            name="Crescent", category=LandmarkCategory.ROAD, polygon=[Point2D(*p) for p in road.exterior.coords[:-1]]
        ),
        Landmark(name="West Road", category=LandmarkCategory.ROAD, polygon=[Point2D(*p) for p in box(0, 94, 110, 102)]),
        Landmark(
            name="East Road", category=LandmarkCategory.ROAD, polygon=[Point2D(*p) for p in box(290, 94, 400, 102)]
        ),
    ]
    g = SceneGraph(
        GeoPriors(
            map_name="crescent",
            bounds=BoundsModel(x_min=0, y_min=0, x_max=400, y_max=400),
            ground_level=0.0,
            landmarks=lms,
        )
    )
    dets = []
    for radius, roof in ((OUTER, Color.RED), (INNER, Color.GRAY)):  # half the houses counted from each end
        for theta in _angles(radius, from_west=True)[:3] + _angles(radius, from_west=False)[:3]:
            dets.append(thing(ObjectClass.BUILDING, _square(_at(radius, theta), theta), roof))
    g.apply(dets, 0)
    return g


def _house(g: SceneGraph, radius: float, k: int, from_west: bool) -> str:
    theta = _angles(radius, from_west)[k]
    x, y = _at(radius, theta)
    return min(g.objects.values(), key=lambda n: math.dist(n.centroid, (x, y))).id


@pytest.fixture(scope="module")
def cg() -> SceneGraph:
    return crescent()


def test_the_centre_line_of_a_curved_road_follows_it():
    arc = shapely.LineString([_at(RADIUS, t) for t in np.linspace(math.pi, 0.0, 60)])
    line = spine(arc.buffer(4.0, cap_style="flat"))
    assert float(line.hausdorff_distance(arc)) < 6.0  # the flat ends' corners only
    assert abs(float(line.length) - float(arc.length)) < 10.0
    top = place(line, (CENTRE[0], CENTRE[1] + OUTER))
    assert abs(abs(top.offset) - 10.0) < 0.5 and abs(top.tangent[1]) < 0.1
    lo, hi = junction_span(line, shapely.box(0, 94, 110, 102))
    assert min(lo, hi) >= 0.0 and (hi - lo) < 6.0


def test_a_straight_road_keeps_its_long_axis():
    line = spine(shapely.box(0, 100, 400, 108))
    assert list(line.coords) == [(0.0, 104.0), (400.0, 104.0)] or list(line.coords) == [(400.0, 104.0), (0.0, 104.0)]


@pytest.mark.parametrize("k", [0, 1, 2])
def test_from_the_west_end_left_is_the_outside_of_the_bend(cg, k):
    assert _query(cg, "Crescent", "West Road", k + 1, "left") == [_house(cg, OUTER, k, from_west=True)]
    assert _query(cg, "Crescent", "West Road", k + 1, "right") == [_house(cg, INNER, k, from_west=True)]


@pytest.mark.parametrize("k", [0, 1, 2])
def test_from_the_east_end_left_is_the_inside_of_the_bend(cg, k):
    assert _query(cg, "Crescent", "East Road", k + 1, "left") == [_house(cg, INNER, k, from_west=False)]
    assert _query(cg, "Crescent", "East Road", k + 1, "right") == [_house(cg, OUTER, k, from_west=False)]


def test_a_count_past_the_houses_on_that_hand_finds_nothing(cg):
    assert _query(cg, "Crescent", "West Road", 7, "left") == []
