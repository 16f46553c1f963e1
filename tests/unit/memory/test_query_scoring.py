"""The scored query: evidence instead of keep-or-drop, and the answer's confidence."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from services.memory.hsg.query.evidence import MISREAD, colour_likelihood, confidence
from shared.schemas import Color, LandmarkCategory, QueryRequest, QueryResult
from tests.unit.memory.helpers import box, car, landmark, priors

DAVEY = landmark("Davey Road", box(0, 100, 400, 108), LandmarkCategory.ROAD, "TrafficRoad")


def run(g: SceneGraph, chain: list[dict], **kw: object) -> QueryResult:
    return QueryExecutor(g).run(QueryRequest(chain=chain, **kw))


def on_davey(*more: dict) -> list[dict]:
    return [
        {"method": "get_geonode_by_name", "args": ["Davey Road"]},
        {"method": "get_child_nodes", "kwargs": {"relation_type": "contains"}},
        {"method": "filter_by_class", "args": ["car"]},
        *more,
    ]


def colour(c: str) -> dict:
    return {"method": "filter_by_attribute", "args": ["color", c]}


def test_a_wrongly_coloured_but_otherwise_perfect_candidate_beats_one_that_meets_nothing_else():
    """ "The red car west of a white car": the target was read as gray; the only red car is alone."""
    g = SceneGraph(priors(DAVEY))
    g.apply(
        [
            car(150, 104, Color.GRAY, heading=0.0),  # car_0001: the target (red, misread)
            car(157, 104, Color.WHITE, heading=0.0),  # car_0002: the white car east of it
            car(60, 104, Color.RED, heading=0.0),  # car_0003: red, with no car near it
        ],
        0,
    )
    west_of_white = {
        "method": "filter_by_relation",
        "kwargs": {"relation": "west_of", "object_class": "car", "color": "white"},
    }
    r = run(g, on_davey(colour("red"), west_of_white))
    assert r.found and r.node_id == "car_0001"
    colour_step = r.trace[3]
    assert colour_step.fallback and colour_step.evidence["car_0001"] == MISREAD
    assert r.trace[4].evidence["car_0001"] == 1.0  # the relation holds for it
    assert r.relaxed and 0.0 < r.match_confidence < 0.5  # a doubted colour is not a sure answer


def test_a_better_relation_margin_wins():
    """ "On the south side of Davey Road": both cars are on the road; the one south of its middle."""
    g = SceneGraph(priors(DAVEY))
    g.apply([car(150, 106.5, Color.WHITE, heading=0.0), car(200, 101.5, Color.WHITE, heading=0.0)], 0)
    south = {"method": "filter_by_relation", "kwargs": {"relation": "south_of", "landmark": "Davey Road"}}
    r = run(g, on_davey(south))
    assert r.node_id == "car_0002" and r.runner_up == "car_0001"
    step = r.trace[-1]
    assert step.evidence["car_0002"] > step.evidence["car_0001"]
    assert "margin" in step.note


def test_confidence_is_high_for_a_clear_winner_and_low_for_a_tie():
    g = SceneGraph(priors(DAVEY))
    g.apply([car(150, 104, Color.WHITE, heading=0.0), car(60, 104, Color.RED, heading=0.0)], 0)
    clear = run(g, on_davey(colour("white")))
    assert clear.node_id == "car_0001" and clear.match_confidence > 0.8

    g.apply([car(250, 104, Color.WHITE, heading=0.0)], 1)
    tie = run(g, on_davey(colour("white")))
    assert tie.found and tie.match_confidence < 0.05
    assert {tie.node_id, tie.runner_up} == {"car_0001", "car_0003"}


def test_the_nearest_pick_separates_by_distance():
    g = SceneGraph(priors(DAVEY))
    g.apply([car(150, 104, Color.WHITE, heading=0.0), car(300, 104, Color.WHITE, heading=0.0)], 0)
    near = {"method": "nearest_to", "args": ["uav"]}
    r = run(g, on_davey(colour("white"), near), uav_position=(140, 150))
    assert r.node_id == "car_0001" and r.runner_up == "car_0002" and r.match_confidence > 0.9


def test_a_landmark_that_is_not_on_the_map_is_reported_not_guessed():
    g = SceneGraph(priors(DAVEY))
    g.apply([car(150, 104, Color.WHITE, heading=0.0)], 0)
    r = run(g, [{"method": "get_geonode_by_name", "args": ["Zzyzx Boulevard"]}, colour("white")])
    assert not r.found and r.match_confidence == 0.0
    assert "no landmark named 'Zzyzx Boulevard' is on the map" in r.trace_text


def test_a_colour_distribution_keeps_a_second_reading_likely():
    """A red car read as gray, with red the detector's second guess, stays a likely red car."""
    g = SceneGraph(priors(DAVEY))
    g.apply([car(150, 104, Color.GRAY, heading=0.0)], 0)
    node = g.objects["car_0001"]
    assert colour_likelihood(node, Color.RED) == MISREAD  # votes alone: gray only
    node.color_mass = {"gray": 0.6, "red": 0.3, "dark_red": 0.1}
    assert colour_likelihood(node, Color.RED) > 0.8
    assert colour_likelihood(node, Color.GRAY) == 1.0


def test_the_strict_query_still_keeps_or_drops():
    g = SceneGraph(priors(DAVEY))
    g.apply([car(150, 104, Color.GRAY, heading=0.0)], 0)
    r = run(g, on_davey(colour("red")), relax=False)
    assert not r.found and r.match_confidence == 0.0


scores = st.floats(min_value=-20.0, max_value=0.0, allow_nan=False)


@given(best=scores, other=scores, more=st.floats(min_value=0.0, max_value=5.0))
def test_confidence_grows_with_the_winner_and_with_the_gap(best: float, other: float, more: float) -> None:
    runner = min(best, other)
    c = confidence(best, runner)
    assert 0.0 <= c <= 1.0
    assert confidence(min(best + more, 0.0), runner) >= c - 1e-12
    assert confidence(best, runner - more) >= c - 1e-12
    assert confidence(best, None) >= c - 1e-12
    assert confidence(best, best) == 0.0


@given(st.floats(min_value=0.0, max_value=10.0), st.floats(min_value=0.0, max_value=10.0), st.floats(0.0, 5.0))
def test_colour_likelihood_grows_with_the_wanted_colours_share(red: float, gray: float, more: float) -> None:
    g = SceneGraph(priors(DAVEY))
    g.apply([car(150, 104, Color.GRAY, heading=0.0)], 0)
    node = g.objects["car_0001"]
    node.color_mass = {"red": red, "gray": gray + 1e-6}
    before = colour_likelihood(node, Color.RED)
    node.color_mass = {"red": red + more, "gray": gray + 1e-6}
    assert colour_likelihood(node, Color.RED) >= before - 1e-12
    assert MISREAD <= before <= 1.0 and not math.isnan(before)
