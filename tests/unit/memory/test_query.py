"""The operation-chain executor: the paper's examples, its fallback traces, and the relaxation ladder."""

from __future__ import annotations

import math

import pytest

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from services.memory.toyscene import BAY_M
from shared.geometry import Point2D, Pose4D
from shared.schemas import Color, LandmarkCategory, QueryRequest
from shared.schemas.query import ChainError
from tests.unit.memory.helpers import box, car, landmark, priors, seen, truth_car

DAVEY = landmark("Davey Road", box(0, 100, 400, 108), LandmarkCategory.ROAD, "TrafficRoad")
CELINE = landmark("Celine Grove", box(0, 300, 400, 306), LandmarkCategory.ROAD, "TrafficRoad")
LOT = landmark("Police Lot", box(200, 150, 260, 190), LandmarkCategory.PARKING_LOT)


def run(g: SceneGraph, chain: list[dict], **kw) -> object:
    return QueryExecutor(g).run(QueryRequest(chain=chain, **kw))


def name(n: str) -> dict:
    return {"method": "get_geonode_by_name", "args": [n]}


def children(rel: str) -> dict:
    return {"method": "get_child_nodes", "kwargs": {"relation_type": rel}}


def cls(c: str) -> dict:
    return {"method": "filter_by_class", "args": [c]}


def colour(c: str) -> dict:
    return {"method": "filter_by_attribute", "args": ["color", c]}


@pytest.fixture
def roads() -> SceneGraph:
    g = SceneGraph(priors(DAVEY, CELINE, LOT))
    g.apply(
        [
            car(150, 104, Color.WHITE, heading=0.0),  # car_0001: the target, on Davey Road
            car(157, 104, Color.GRAY, heading=0.0),  # car_0002: east of it, on the road
            car(60, 104, Color.RED, heading=0.0),  # car_0003: on the road, far west
            car(220, 170, Color.WHITE),  # car_0004: a white car in the lot (a distractor)
            car(230, 170, Color.SILVER),  # car_0005
        ],
        0,
    )
    return g


def test_the_paper_prompt_example(roads):
    """ "A white car parked on Davey Road with one gray car in front of it" (appendix prompt)."""
    r = run(roads, [name("Davey Road"), children("contains"), cls("vehicle"), colour("white")])
    assert r.found and r.node_id == "car_0001" and r.position == Point2D(150, 104)
    assert not r.relaxed and r.trials == 0
    assert r.trace_text == (
        "get_geonode_by_name('Davey Road') → 1 node; get_child_nodes(relation_type=contains) → 3 nodes; "
        "filter_by_class(vehicle) → 3 nodes; filter_by_attribute(color=white) → 1 node. "
        "Query completed: 1 node found — car_0001 (object) at (150.0, 104.0), confidence 0.90."
    )


def test_the_gray_car_in_front_is_a_relation_filter(roads):
    chain = [name("Davey Road"), children("contains"), cls("car")]
    chain.append(
        {"method": "filter_by_relation", "kwargs": {"relation": "west_of", "object_class": "car", "color": "gray"}}
    )
    r = run(roads, chain)
    assert r.node_id == "car_0001" and r.trace[-1].count == 1


def test_case_2_fallback_trace_ends_on_the_landmark():
    """Case 2: nothing is near Celine Grove; every constraint falls back and the landmark is the answer."""
    g = SceneGraph(priors(DAVEY, CELINE, LOT))
    g.apply([car(220, 170, Color.WHITE)], 0)
    r = run(
        g, [name("Celine Grove"), children("adjacent_to"), cls("vehicle"), colour("white")], uav_position=(200, 284)
    )
    assert r.found and r.node_id == "lm_0001" and r.node_layer == "landmark"
    assert r.relaxed and r.trials == 3
    assert [t.count for t in r.trace] == [1, 1, 1, 1]
    assert [t.fallback for t in r.trace] == [False, True, True, True]
    assert r.trace_text == (
        "get_geonode_by_name('Celine Grove') → 1 node; "
        "get_child_nodes(relation_type=adjacent_to) → 0 → fallback (constraint dropped): 1 node; "
        "filter_by_class(vehicle) → 0 → fallback (constraint dropped (landmarks only)): 1 node; "
        "filter_by_attribute(color=white) → 0 → fallback (constraint dropped): 1 node. "
        "Query completed: 1 node found — lm_0001 Celine Grove (geo) at (200.0, 303.0), confidence 1.00, "
        "distance = 19.00 m."
    )


def test_adjacent_to_relaxes_to_contains():
    """The paper's own example: a required "adjacent to" relaxed to the broader "contains"."""
    g = SceneGraph(priors(LOT))
    g.apply([car(220, 170, Color.WHITE), car(240, 170, Color.RED)], 0)
    r = run(g, [name("Police Lot"), children("near_corner"), cls("car"), colour("red")])
    assert r.found and r.node_id == "car_0002"
    step = r.trace[1]
    assert step.fallback and step.note == "near_corner → near_corner,adjacent_to,contains" and step.count == 2


def test_colour_relaxes_to_its_family_before_it_is_dropped(roads):
    r = run(roads, [name("Police Lot"), children("contains"), cls("car"), colour("gray")])
    assert r.node_id == "car_0005"  # the silver one: gray's neighbour
    assert r.trace[-1].note == "colour gray → its family"


def test_a_filter_failure_widens_the_upstream_relation():
    """No white car on the road, but one just beside it: better than any car on it."""
    g = SceneGraph(priors(DAVEY))
    g.apply(
        [car(100, 104, Color.RED, heading=0.0), car(200, 104, Color.GRAY, heading=0.0), car(150, 112, Color.WHITE)], 0
    )
    r = run(g, [name("Davey Road"), children("contains"), cls("vehicle"), colour("white")])
    assert r.node_id == "car_0003"
    assert r.trace[-1].note == "widened step 2 get_child_nodes (contains → contains,adjacent_to)"


def test_nothing_found_says_so():
    g = SceneGraph(priors(DAVEY))
    r = run(g, [name("Davey Road"), children("contains")], relax=False)
    assert not r.found and r.node_id is None and r.position is None
    assert r.trace_text.endswith("Query completed: nothing found (relaxation is off).")
    r = run(SceneGraph(priors()), [name("Davey Road"), children("contains"), cls("car")])
    assert not r.found and "nothing found" in r.trace_text


def test_trials_are_bounded(roads):
    r = run(roads, [name("Celine Grove"), children("adjacent_to"), cls("vehicle")], max_trials=1)
    assert not r.found and r.trials == 1
    assert r.trace[-1].note == "no trials left (max_trials=1)"


def test_names_are_typo_tolerant(roads):
    assert run(roads, [name("davey raod")]).node_id == "lm_0000"
    r = run(roads, [name("Davy Rd")])
    assert r.node_id == "lm_0000" and (r.trace[0].fallback or r.trace[0].count == 1)
    assert not run(roads, [name("Zebra Crossing Plaza")], relax=False).found


def test_get_child_nodes_uses_every_current_node():
    a = landmark("North Lot", box(0, 0, 50, 40), LandmarkCategory.PARKING_LOT)
    b = landmark("South Lot", box(100, 0, 150, 40), LandmarkCategory.PARKING_LOT)
    g = SceneGraph(priors(a, b))
    g.apply([car(20, 20, Color.BLUE), car(120, 20, Color.BLUE)], 0)
    r = run(g, [cls("parking_lot"), children("contains"), cls("car")])
    assert set(r.candidates) == {"car_0001", "car_0002"}  # the reference used only the first parent


def test_ties_are_broken_deterministically(roads):
    chain = [name("Police Lot"), children("contains"), cls("car")]
    first = run(roads, chain)
    assert first.candidates == ["car_0004", "car_0005"] and first.node_id == "car_0004"
    assert all(run(roads, chain).node_id == "car_0004" for _ in range(3))


def test_a_chain_that_does_not_bind_raises_with_the_step(roads):
    with pytest.raises(ChainError) as exc:
        run(roads, [name("Davey Road"), {"method": "filter_by_class", "args": ["spaceship"]}])
    assert exc.value.step == 1


# --- the paper's failure case 5, on a lot of identical-looking cars --------------------------

CUSTODY = "West Midlands Police Custody Suite"


def custody_lot() -> tuple[SceneGraph, tuple[float, float]]:
    """Three rows of 8 cars; the middle row and the north row both hold "dark red between red and gray"."""
    lot = landmark(CUSTODY, box(100, 100, 130, 140), LandmarkCategory.PARKING_LOT)
    pattern = [Color.GRAY, Color.WHITE, Color.RED, Color.DARK_RED, Color.GRAY, Color.GRAY, Color.GRAY, Color.WHITE]
    south = [Color.WHITE] * 8
    cars = []
    for r, (y, colours) in enumerate(((133.0, pattern), (120.0, pattern), (107.0, south))):
        cars += [truth_car(f"{r}/{k}", 104 + k * BAY_M, y, c) for k, c in enumerate(colours)]
    g = SceneGraph(priors(lot))
    for step, pose in enumerate(
        Pose4D(115 + dx, 120 + dy, 50, yaw) for dx, dy, yaw in ((0, 0, 1.57), (5, -4, 0.4), (-3, 6, -2.0))
    ):
        g.apply(seen(cars, pose), step)
    assert len(g.objects) == len(cars)  # nothing was merged away (the paper's failure)
    return g, (104 + 3 * BAY_M, 120.0)


def test_case_5_the_dark_red_car_in_the_middle_row_between_a_red_and_a_gray_car():
    g, truth = custody_lot()
    chain = [
        name(CUSTODY),
        children("contains"),
        cls("car"),
        {"method": "select_ordinal", "kwargs": {"position": "middle", "from_side": "north", "unit": "row"}},
        colour("dark_red"),
        {
            "method": "filter_by_relation",
            "kwargs": {"relation": "between", "object_class": "car", "color": "red", "other_color": "gray"},
        },
    ]
    r = run(g, chain)
    assert r.found and not r.relaxed
    assert [t.count for t in r.trace] == [1, 24, 24, 8, 1, 1]
    assert math.dist(r.position, truth) < 0.05


def test_between_needs_two_distinct_neighbours_on_opposite_sides():
    g, _ = custody_lot()
    two_grays = {"relation": "between", "object_class": "car", "color": "gray", "other_color": "gray"}
    chain = [name(CUSTODY), children("contains"), colour("gray"), {"method": "filter_by_relation", "kwargs": two_grays}]
    r = run(g, chain, relax=False)
    # gray cars with a gray car on each side: only the 6th of each pattern row (G G G at 4, 5, 6)
    xs = sorted(round(g.node(i).centroid[0], 1) for i in r.candidates)
    assert xs == [round(104 + 5 * BAY_M, 1)] * 2
    one_side = {"relation": "between", "object_class": "car", "color": "dark_red", "other_color": "dark_red"}
    chain[-1] = {"method": "filter_by_relation", "kwargs": one_side}
    assert not run(g, chain, relax=False).found  # one dark red neighbour is not two


def test_second_from_the_left_as_seen_from_a_road():
    g, _ = custody_lot()
    south_road = landmark("Bragg Road", box(80, 80, 160, 88), LandmarkCategory.ROAD)
    north_road = landmark("Hill Street", box(80, 160, 160, 168), LandmarkCategory.ROAD)
    g2 = SceneGraph(priors(*g.priors.landmarks, south_road, north_road))
    g2.apply([car(104 + k * BAY_M, 120.0, Color.WHITE) for k in range(5)], 0)
    row = [name(CUSTODY), children("contains")]

    def second(viewer: str) -> float:
        step = {"method": "select_ordinal", "kwargs": {"position": 2, "from_side": "left", "viewer": viewer}}
        return run(g2, [*row, step]).position.x

    assert second("Bragg Road") == pytest.approx(104 + BAY_M)  # looking north: left is west
    assert second("Hill Street") == pytest.approx(104 + 3 * BAY_M)  # looking south: left is east
    no_viewer = {"method": "select_ordinal", "kwargs": {"position": "last", "from_side": "left"}}
    assert run(g2, [*row, no_viewer]).position.x == pytest.approx(104 + 4 * BAY_M)  # last from the west


def test_ordinal_out_of_range_is_clamped_as_a_fallback():
    g = SceneGraph(priors(LOT))
    g.apply([car(210, 170), car(213, 170)], 0)
    step = {"method": "select_ordinal", "kwargs": {"position": 5, "from_side": "west"}}
    r = run(g, [name("Police Lot"), children("contains"), step])
    assert r.position.x == pytest.approx(213) and r.trace[-1].note == "position 5 → the last one"


def test_middle_of_an_even_count_keeps_both():
    g = SceneGraph(priors(LOT))
    g.apply([car(205 + 10 * k, 170) for k in range(4)], 0)
    step = {"method": "select_ordinal", "kwargs": {"position": "middle", "from_side": "west"}}
    r = run(g, [name("Police Lot"), children("contains"), step])
    assert sorted(g.node(i).centroid[0] for i in r.candidates) == [215.0, 225.0]


def test_nearest_to_the_uav_and_to_a_landmark(roads):
    chain = [cls("car"), {"method": "nearest_to", "args": ["uav"]}]
    assert run(roads, chain, uav_position=(62, 110)).node_id == "car_0003"
    assert not run(roads, chain, relax=False).found  # no UAV position given
    chain = [cls("car"), colour("white"), {"method": "nearest_to", "args": ["Police Lot"]}]
    assert run(roads, chain).node_id == "car_0004"


def test_between_two_named_landmarks_keeps_what_lies_between_them():
    west = landmark("Greggs", box(100, 100, 130, 130))
    east = landmark("Ashdown Library", box(200, 100, 230, 130))
    g = SceneGraph(priors(west, east))
    g.apply([car(165, 115, Color.WHITE), car(165, 175, Color.WHITE), car(260, 115, Color.WHITE)], 0)
    pair = {"relation": "between", "landmark": "Greggs", "other_landmark": "Ashdown Library"}
    chain = [name("Greggs"), children(["adjacent_to", "north_of", "east_of", "south_of", "west_of"]), cls("car")]
    chain += [{"method": "filter_by_relation", "kwargs": pair}]
    r = run(g, chain, relax=False)
    xs = sorted(tuple(round(c) for c in g.node(i).centroid) for i in r.candidates)
    assert xs == [(165, 115)]  # the car north of both and the one beyond the library are not between
    assert "between 'Greggs' and 'Ashdown Library'" in " ".join(t.detail for t in r.trace)


def test_between_a_landmark_and_an_object_keeps_what_lies_between_the_two():
    """ "the car between Greggs and the red van": the pair is a named landmark and a described object."""
    g = SceneGraph(priors(landmark("Greggs", box(100, 100, 130, 130))))
    g.apply([car(200, 115, Color.RED), car(165, 115, Color.WHITE), car(165, 175, Color.WHITE)], 0)
    g.apply([car(230, 115, Color.WHITE)], 1)  # beyond the red car: not between
    pair = {"relation": "between", "landmark": "Greggs", "object_class": "car", "color": "red"}
    chain = [cls("car"), colour("white"), {"method": "filter_by_relation", "kwargs": pair}]
    r = run(g, chain, relax=False)
    assert sorted(tuple(round(c) for c in g.node(i).centroid) for i in r.candidates) == [(165, 115)]
    assert "between 'Greggs' and red car" in " ".join(t.detail for t in r.trace)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"relation": "between", "landmark": "Greggs"},
        {"relation": "between", "landmark": "Greggs", "other_landmark": "Greggs"},
        {"relation": "near", "landmark": "Greggs", "other_landmark": "Ashdown Library"},
    ],
)
def test_between_landmarks_needs_two_different_ones(kwargs):
    g = SceneGraph(priors(landmark("Greggs", box(100, 100, 130, 130))))
    with pytest.raises(ChainError, match="landmark"):
        run(g, [name("Greggs"), {"method": "filter_by_relation", "kwargs": kwargs}])


def test_a_count_from_the_edge_of_the_map_runs_inwards_from_the_nearest_edge():
    g = SceneGraph(priors(landmark("Greggs", box(200, 200, 230, 230))))
    g.apply([car(200.0, y, Color.WHITE) for y in (360.0, 390.0, 375.0)], 0)  # a column by the north edge
    count = {"method": "select_ordinal", "kwargs": {"position": 2, "from_side": "map_edge"}}
    r = run(g, [cls("car"), count], relax=False)
    assert [tuple(round(c) for c in g.node(i).centroid) for i in r.candidates] == [(200, 375)]
    g2 = SceneGraph(priors(landmark("Greggs", box(200, 200, 230, 230))))
    g2.apply([car(x, 200.0, Color.WHITE) for x in (10.0, 40.0, 25.0)], 0)  # a line by the west edge
    r2 = run(g2, [cls("car"), count], relax=False)
    assert [tuple(round(c) for c in g2.node(i).centroid) for i in r2.candidates] == [(25, 200)]


def test_at_the_end_of_a_road_is_by_its_dead_end():
    close = landmark("Marlow Close", box(100, 200, 300, 208), LandmarkCategory.ROAD)  # dead end at x = 300
    through = landmark("Fenwick Street", box(92, 100, 100, 300), LandmarkCategory.ROAD)  # meets it at x = 100
    g = SceneGraph(priors(close, through))
    g.apply([car(305.0, 215.0, Color.WHITE), car(110.0, 215.0, Color.WHITE), car(200.0, 215.0, Color.WHITE)], 0)
    at_end = {"method": "filter_by_relation", "kwargs": {"relation": "at_end_of", "landmark": "Marlow Close"}}
    r = run(g, [cls("car"), at_end], relax=False)
    assert [tuple(round(c) for c in g.node(i).centroid) for i in r.candidates] == [(305, 215)]
    lone = SceneGraph(priors(landmark("Marlow Close", box(100, 200, 300, 208), LandmarkCategory.ROAD)))
    lone.apply([car(305.0, 215.0, Color.WHITE), car(95.0, 215.0, Color.WHITE), car(200.0, 215.0, Color.WHITE)], 0)
    both = run(lone, [cls("car"), at_end], relax=False)  # no other road: both ends are dead ends
    assert sorted(round(lone.node(i).centroid[0]) for i in both.candidates) == [95, 305]


def test_the_road_ends_are_found_once_per_query_not_per_candidate(monkeypatch):
    """The dead ends of "at the end of X" need the union of every other road: one union a query,
    however many candidates it tests (it was one per candidate node)."""
    import services.memory.hsg.query.context as context

    close = landmark("Marlow Close", box(100, 200, 300, 208), LandmarkCategory.ROAD)
    through = landmark("Fenwick Street", box(92, 100, 100, 300), LandmarkCategory.ROAD)
    g = SceneGraph(priors(close, through))
    g.apply([car(110.0 + 10 * k, 215.0, Color.WHITE) for k in range(20)], 0)
    calls: list[int] = []
    union_all = context.shapely.union_all

    def counted(*args: object, **kw: object) -> object:
        calls.append(1)
        return union_all(*args, **kw)

    monkeypatch.setattr(context.shapely, "union_all", counted)
    at_end = {"method": "filter_by_relation", "kwargs": {"relation": "at_end_of", "landmark": "Marlow Close"}}
    r = run(g, [cls("car"), at_end], relax=False)
    assert sorted(round(g.node(i).centroid[0]) for i in r.candidates) == [280, 290, 300]
    assert len(calls) <= 2  # the other roads' union for the ends, the roads' union for the context
