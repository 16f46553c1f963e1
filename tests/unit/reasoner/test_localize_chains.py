"""Parse → op chain → ground-truth scene-graph query, one test per failure family of ``bench localize``.

Each description is parsed with the street's landmark names (plain names, as the orchestrator sends
them), the chain is checked for the step that family needs, and the chain is run on the street's
scene graph (every object a perfect detection) with memory's executor: the chosen node must be the
target. The street is :mod:`tests.unit.memory.street`.
"""

from __future__ import annotations

import pytest

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from services.reasoner.parsing import InstructionParser
from shared.schemas import ObjectClass, OpMethod, QueryRequest, QueryResult
from shared.schemas.query import Operation
from tests.unit.memory.street import NAMES, house, node_at, street


@pytest.fixture(scope="module")
def g() -> SceneGraph:
    return street()


@pytest.fixture(scope="module")
def parser() -> InstructionParser:
    return InstructionParser()


def chain_of(parser: InstructionParser, text: str) -> list[Operation]:
    return parser.parse(text, NAMES).op_chain


def run(g: SceneGraph, chain: list[Operation]) -> QueryResult:
    return QueryExecutor(g).run(QueryRequest(chain=chain, relax=True, uav_position=(200.0, 300.0)))


def step(chain: list[Operation], method: OpMethod, n: int = 0) -> Operation:
    return [op for op in chain if op.method is method][n]


def test_nth_house_from_the_corner_counts_the_front_row_from_that_road(g, parser):
    """Was: Calthorpe Place primary, no ordinal, nearest to Calthorpe Place (the shed or another house)."""
    text = "The brown-roofed home on Portland Lane, 6th from the corner with Calthorpe Place."
    d = parser.parse(text, NAMES)
    assert d.parsed.primary_landmark == "Portland Lane"
    chain = d.op_chain
    fronts = step(chain, OpMethod.FILTER_BY_RELATION)
    assert fronts.kwargs == {"relation": "fronts", "landmark": "Portland Lane"}
    count = step(chain, OpMethod.SELECT_ORDINAL)
    assert count.kwargs == {"position": 6, "from_landmark": "Calthorpe Place", "along": "Portland Lane"}
    methods = [op.method for op in chain]
    assert methods.index(OpMethod.SELECT_ORDINAL) < methods.index(OpMethod.FILTER_BY_ATTRIBUTE)  # the colour checks
    r = run(g, chain)
    assert r.node_id == house(g, 5) and not r.relaxed


def test_the_count_can_start_from_a_road_named_without_the_word_corner(g, parser):
    text = "On the south side of Portland Lane, the 7th house from Calthorpe Place, with a brown roof."
    chain = chain_of(parser, text)
    assert step(chain, OpMethod.SELECT_ORDINAL).kwargs["from_landmark"] == "Calthorpe Place"
    assert {"relation": "south_of", "landmark": "Portland Lane"} in [op.kwargs for op in chain]
    assert run(g, chain).node_id == house(g, 6, north=False)


def test_a_driveway_car_near_a_corner_is_nearest_to_that_corner(g, parser):
    """Was: nearest_to('Portland Lane'), a tie between the driveway cars by both corners."""
    text = "The red vehicle parked in a driveway on Portland Lane near the corner with priory avenue."
    chain = chain_of(parser, text)
    assert chain[-1].method is OpMethod.NEAREST_TO
    assert chain[-1].args == ["Portland Lane"] and chain[-1].kwargs == {"other": "Priory Avenue"}
    assert {"relation": "adjacent_to", "object_class": "building"} in [op.kwargs for op in chain]  # in a driveway
    r = run(g, chain)
    assert r.node_id == node_at(g, 328.5, 112.5, ObjectClass.CAR)  # not the red car on the road, nor by Calthorpe


def test_a_lot_row_is_selected_before_the_ordinal(g, parser):
    """Was: no row step, so "first from the west" ran over every row of the lot."""
    text = "In the parking lot of Great Barr Car Park, it is the first vehicle from the west end in the top row."
    chain = chain_of(parser, text)
    row = step(chain, OpMethod.SELECT_ORDINAL, 0)
    assert row.args == [1, "top", "row"]
    assert step(chain, OpMethod.SELECT_ORDINAL, 1).args == [1, "west", "object"]
    assert run(g, chain).node_id == node_at(g, 166.0, 232.5, ObjectClass.CAR)


def test_the_second_row_from_the_top_is_the_back_to_back_one(g, parser):
    chain = chain_of(parser, "The white car in the 2nd row from the top of the Great Barr Car Park car park.")
    r = run(g, chain)
    assert r.found and g.node(r.node_id).centroid[1] == pytest.approx(227.5)


def test_a_house_with_a_car_in_its_driveway_owns_the_car_straight_in_front(g, parser):
    """The white car by south house 0 is nearer to it but stands in front of house 1: not house 0's."""
    text = "The house on Portland Lane with a white roof and a white car in the driveway."
    chain = chain_of(parser, text)
    assert step(chain, OpMethod.FILTER_BY_RELATION, 1).kwargs == {
        "relation": "with",
        "object_class": "vehicle",
        "color": "white",
    }
    assert run(g, chain).node_id == house(g, 4)


def test_across_the_road_from_a_landmark_needs_a_road_in_between(g, parser):
    """Was: the red house next to the One Stop (adjacent, nearest) rather than the one across the road."""
    chain = chain_of(parser, "The house with a red roof across the road from One Stop.")
    assert chain[1].kwargs == {"relation_type": ["across_from"]}
    assert run(g, chain).node_id == node_at(g, 72.0, 87.0, ObjectClass.BUILDING)


def test_next_to_a_van_widens_the_distance_before_the_colour(g, parser):
    text = "The silver car parked in a driveway on Portland Lane, next to a white van."
    r = run(g, chain_of(parser, text))
    assert r.node_id == node_at(g, 146.0, 112.5, ObjectClass.CAR)
    assert any("within 5 m" in t.note for t in r.trace)


def test_a_car_on_a_road_on_a_side_of_a_landmark(g, parser):
    text = "The red car on Portland Lane, east of the One Stop building."
    d = parser.parse(text, NAMES)
    assert d.parsed.primary_landmark == "One Stop"
    kwargs = [op.kwargs for op in d.op_chain]
    assert {"relation": "inside", "landmark": "Portland Lane"} in kwargs
    assert {"relation": "east_of", "landmark": "One Stop"} in kwargs
    assert run(g, d.op_chain).node_id == node_at(g, 97.0, 104.0, ObjectClass.CAR)


def test_a_landmark_is_not_its_own_neighbour(g, parser):
    """The One Stop's own sighting is a building next to the One Stop; it is never the answer."""
    r = run(g, chain_of(parser, "The building next to One Stop."))
    assert r.found and g.node(r.node_id).centroid != pytest.approx((75.0, 123.0))


def test_typos_in_the_words_a_chain_hinges_on(parser):
    d = parser.parse("The blue car in a driveawy on Portland Lane near the cornre with Priory Avenue.", NAMES)
    assert d.spec is not None and d.spec.driveway
    assert d.op_chain[-1].kwargs == {"other": "Priory Avenue"}
    d = parser.parse("The parking lot on the south side of Ohne Stop.", ["One Stop"])
    assert d.parsed.primary_landmark == "One Stop"
