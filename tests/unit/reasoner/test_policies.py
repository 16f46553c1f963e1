"""Offline stage policies: Navigate toward the relation's side, Search by coverage, Localize by chain."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from services.reasoner.episodes import EpisodeStore
from services.reasoner.policies.grid import Grid, decode_explored, encode_explored, footprint_half_side
from services.reasoner.policies.moves import replay
from services.reasoner.policies.regions import distance_to, polygon
from shared.errors import InvalidInput
from shared.schemas import PLANAR_MOVES, Action, ObjectSummary, ScmLayers, Strategy, bind_chain, parse_chain
from tests.unit.reasoner.helpers import BOUNDS, MCD, ONE_STOP, WALSALL, decide, explored_grid, fly, layers, request

N = Strategy.NAVIGATE
S = Strategy.SEARCH
L = Strategy.LOCALIZE
POSE = (30.0, 30.0, 55.0, math.pi / 2)


# --- the explored grid --------------------------------------------------------------------------


def test_explored_grid_round_trip_and_north_row():
    g = explored_grid(rows_north=1)
    scm = layers(g)
    back = decode_explored(scm)
    assert back.shape == (40, 40) and back[0].all() and not back[1:].any()
    cell = Grid.of(scm).cell_of(5.0, 395.0)
    assert cell == (0, 0)  # row 0 is the north edge


def test_bad_explored_layer_is_invalid_input():
    scm = ScmLayers(bounds=BOUNDS, cell_m=10, width=40, height=40, explored_b64="AAAA")
    with pytest.raises(InvalidInput):
        decode_explored(scm)
    scm = ScmLayers(bounds=BOUNDS, cell_m=10, width=40, height=40, explored_b64="not base64!")
    with pytest.raises(InvalidInput):
        decode_explored(scm)


def test_footprint_square_is_never_optimistic():
    assert footprint_half_side(50, math.pi / 2) == pytest.approx(50)
    assert footprint_half_side(50, math.pi / 4) == pytest.approx(50 / math.sqrt(2))


# --- Navigate ------------------------------------------------------------------------------------


def test_navigate_moves_straight_toward_the_landmark_and_stops_planning_at_50_m():
    d = decide(request("the white car next to the One Stop", N, POSE))
    assert not d.stage_done and 1 <= len(d.actions) <= 10
    pts = replay(POSE[0], POSE[1], d.actions)
    region = polygon(ONE_STOP)
    dists = [distance_to(region, *p) for p in [(POSE[0], POSE[1]), *pts]]
    assert all(b < a for a, b in itertools.pairwise(dists))
    assert "One Stop" in d.reasoning and "°" in d.reasoning
    near = (200.0, 130.0, 55.0, math.pi / 2)  # 70 m south of the building
    d = decide(request("the white car next to the One Stop", N, near))
    end = replay(near[0], near[1], d.actions)[-1]
    assert (
        distance_to(region, *end) <= 50.0
        and distance_to(region, *replay(near[0], near[1], d.actions[:-1])[-1] if len(d.actions) > 1 else near[:2])
        > 50.0
    )


def test_navigate_is_done_within_50_m_of_the_region():
    d = decide(request("the white car next to the One Stop", N, (230.0, 170.0, 55.0, 0.0)))
    assert d.stage_done and d.actions == []


def test_navigate_heads_for_the_side_the_relation_points_to():
    d = decide(request("The white car parked north of the One Stop building", N, (380.0, 380.0, 55.0, 0.0)))
    assert d.waypoint is not None and d.waypoint[1] >= 220.0 - 10.0  # the north half (centroid y = 220)
    d2 = decide(request("The white car parked south of the One Stop building", N, (380.0, 380.0, 55.0, 0.0)))
    assert d2.waypoint is not None and d2.waypoint[1] <= 220.0 + 10.0


def test_navigate_to_a_road_heads_for_the_stretch_nearest_the_other_landmark():
    text = "The blue car on Walsall Road across from the McDonald's"
    d = decide(request(text, N, (20.0, 380.0, 55.0, 0.0), landmark="Walsall Road"))
    assert d.waypoint is not None and d.waypoint[0] > 250.0  # not the nearest point of the road (x ≈ 20)


def test_navigate_without_a_known_landmark_is_done():
    d = decide(request("the car", N, POSE, landmark="Atlantis", landmarks=[]))
    assert d.stage_done and not d.actions


def test_navigate_never_leaves_the_map():
    d = decide(request("the car at One Stop", N, (1.0, 399.0, 55.0, 0.0)))
    for x, y in replay(1.0, 399.0, d.actions):
        assert BOUNDS.to_bounds().contains(x, y)


# --- Search --------------------------------------------------------------------------------------


def test_search_covers_the_area_without_wandering():
    run = fly("the white car next to the One Stop", (230.0, 150.0))
    last = run["decisions"][-1]
    assert last.stage_done and "Coverage reached" in last.reasoning
    assert run["steps"] <= 60
    assert _unique(run["positions"]) >= 0.95  # (almost) no position visited twice


def test_search_is_biased_to_the_relations_side():
    north = fly("The white car parked north of the One Stop building", (230.0, 150.0))
    south = fly("The white car parked south of the One Stop building", (230.0, 150.0))
    assert max(p[1] for p in north["positions"]) > max(p[1] for p in south["positions"]) + 20.0
    assert south["steps"] < north["steps"]  # the south side is in view from the start


def test_search_ends_on_a_confident_candidate():
    cand = ObjectSummary(id="obj_7", **{"class": "car"}, color="white", position=(230.0, 250.0), confidence=0.9)
    other = ObjectSummary(id="obj_8", **{"class": "car"}, color="red", position=(210.0, 250.0), confidence=0.9)
    g = explored_grid(rows_north=40)  # all explored before Search; only Search-time views count here
    req = request(
        "the white car next to the One Stop", S, (230.0, 180.0, 55.0, math.pi / 2), scm=layers(g, [cand, other])
    )
    # the candidate rule applies once the configured share of the area is seen (41 % here)
    d = decide(req, search_counts_earlier_views=False, search_candidate_min_coverage=0.25)
    assert d.stage_done and "obj_7" in d.reasoning and d.waypoint == (230.0, 250.0)
    assert not decide(req, search_counts_earlier_views=False, search_candidate_min_coverage=0.6).stage_done
    req = request(
        "the black car next to the One Stop", S, (230.0, 180.0, 55.0, math.pi / 2), scm=layers(g, [cand, other])
    )
    assert (
        "candidate" not in decide(req, search_counts_earlier_views=False, search_candidate_min_coverage=0.25).reasoning
    )


def test_ground_seen_before_search_counts_only_when_configured():
    req = request(
        "the white car next to the One Stop", S, (230.0, 180.0, 55.0, math.pi / 2), scm=layers(explored_grid(40))
    )
    d = decide(req)  # the default: glimpses from Navigate are not a search
    assert not d.stage_done and d.actions
    d = decide(req, search_counts_earlier_views=True)
    assert d.stage_done and "Coverage reached" in d.reasoning


def test_search_candidate_needs_the_named_neighbours():
    target = ObjectSummary(id="t", **{"class": "car"}, color="black", position=(230.0, 250.0), confidence=0.9)
    red = ObjectSummary(id="r", **{"class": "car"}, color="red", position=(225.0, 250.0), confidence=0.9)
    white = ObjectSummary(id="w", **{"class": "car"}, color="white", position=(235.0, 250.0), confidence=0.9)
    g = explored_grid(rows_north=40)
    text = "the black car between a red car and a white car next to the One Stop"
    pose = (230.0, 180.0, 55.0, math.pi / 2)
    kw = {"search_counts_earlier_views": False, "search_candidate_min_coverage": 0.25}
    assert not decide(request(text, S, pose, scm=layers(g, [target, red])), **kw).stage_done
    assert decide(request(text, S, pose, scm=layers(g, [target, red, white])), **kw).stage_done


def test_search_stops_when_the_budget_is_spent():
    req = request("the white car next to the One Stop", S, POSE, stage_steps=60, scm=layers(explored_grid()))
    d = decide(req, search_step_budget=60)
    assert d.stage_done and "budget" in d.reasoning


def test_search_without_scm_plans_on_its_own_memory():
    run = fly("the white car next to the One Stop", (230.0, 150.0), with_scm=False)
    assert run["decisions"][-1].stage_done and run["steps"] <= 60
    assert _unique(run["positions"]) >= 0.95


def test_search_decides_from_its_request_alone():
    """A retried, re-run or other replica's request gets the same answer: no state between calls."""
    trail = [(230.0, 150.0 + 5 * i, 55.0, math.pi / 2) for i in range(6)]
    for scm in (None, layers(explored_grid(rows_north=5))):
        req = request("the white car next to the One Stop", S, trail[-1], scm=scm, stage_steps=5, stage_trail=trail)
        first = decide(req)
        assert first.actions and decide(req) == first


def test_search_counts_the_ground_flown_in_this_stage():
    here = (230.0, 220.0, 25.0, 0.0)  # 20 m up: a 40 m square footprint
    flown = [(170.0 + 15 * i, 270.0, 25.0, 0.0) for i in range(9)]  # a pass along the north side
    text = "the white car next to the One Stop"
    fresh = decide(request(text, S, here, stage_steps=8))
    later = decide(request(text, S, here, stage_steps=8, stage_trail=flown))
    assert fresh.coverage is not None and later.coverage is not None
    assert later.coverage > fresh.coverage + 0.05


def test_search_without_a_landmark_covers_around_where_it_began():
    run = fly("the gray van", (200.0, 200.0), landmark=None, max_steps=120)
    xs = [p[0] for p in run["positions"]]
    ys = [p[1] for p in run["positions"]]
    assert max(abs(x - 200) for x in xs) <= 110 and max(abs(y - 200) for y in ys) <= 110
    assert run["decisions"][-1].stage_done


def test_search_actions_stay_in_the_action_space_and_map():
    d = decide(request("the white car next to the One Stop", S, (395.0, 395.0, 55.0, 0.3), scm=layers(explored_grid())))
    assert all(a in PLANAR_MOVES for a in d.actions)
    for x, y in replay(395.0, 395.0, d.actions):
        assert BOUNDS.to_bounds().contains(x, y)


# --- Localize ------------------------------------------------------------------------------------


def test_localize_returns_the_op_chain():
    d = decide(request("the white car next to the One Stop", L, POSE))
    assert d.stage_done and d.op_chain
    bind_chain(parse_chain([op.json_dict() for op in d.op_chain]))
    assert d.op_chain[0].args == ["One Stop"]


def test_localize_points_at_the_best_matching_object():
    cand = ObjectSummary(id="obj_7", **{"class": "car"}, color="white", position=(230.0, 250.0), confidence=0.7)
    req = request(
        "the white car next to the One Stop", L, (230.0, 200.0, 55.0, 0.0), scm=layers(explored_grid(), [cand])
    )
    d = decide(req)
    assert d.waypoint == (230.0, 250.0) and d.actions and Action.STOP not in d.actions


def test_policies_are_registered_by_stage():
    from services.reasoner.policies import POLICIES

    assert POLICIES.names() == ["Localize", "Navigate", "Search"]


def test_episode_store_is_bounded():
    store = EpisodeStore(2)
    for i in range(5):
        store.get(f"e{i}")
    assert len(store) == 2 and store.peek("e0") is None and store.peek("e4") is not None


def _unique(positions):
    keys = {(round(x, 1), round(y, 1)) for x, y in positions}
    return len(keys) / len(positions)


def test_encode_matches_the_packbits_contract():
    grid = np.zeros((3, 5), dtype=bool)
    grid[0, 4] = True
    raw = encode_explored(grid)
    scm = ScmLayers(bounds=BOUNDS, cell_m=80, width=5, height=3, explored_b64=raw)
    assert decode_explored(scm)[0, 4] and decode_explored(scm).sum() == 1


__all__ = ["MCD", "WALSALL"]


def test_a_short_plan_holds_its_course_to_the_interval_inside_the_map():
    from services.reasoner.policies.moves import hold_course
    from shared.geometry import Bounds
    from shared.schemas.actions import Action

    got = hold_course(0.0, 0.0, [Action.TURN_LEFT, Action.EAST], limit=10)
    assert got == [Action.TURN_LEFT, *[Action.EAST] * 9]
    walled = hold_course(0.0, 0.0, [Action.EAST], limit=10, bounds=Bounds(-100.0, -100.0, 22.0, 100.0))
    assert walled == [Action.EAST] * 4  # 5 m moves: x = 20 is the last inside
    assert hold_course(0.0, 0.0, [Action.EAST, Action.STOP], limit=10) == [Action.EAST, Action.STOP]
    assert hold_course(0.0, 0.0, [Action.ASCEND], limit=10) == [Action.ASCEND]  # no heading to hold
