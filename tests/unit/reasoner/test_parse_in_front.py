""" "In front of" an unnamed building reaches the chain as ``filter_by_relation(in_front_of, object_class=…)``.

Every sentence is written for this file (none from the real CityNav texts, the generator's phrase
banks or the paraphrase fixture). The reading is by the phrase's structure: the relation head
("in front of", "outside", "out front of") and what its object is (a building, a vehicle, a
named landmark, or the target itself), not by one wording.
"""

from __future__ import annotations

from typing import Any

import pytest

from services.memory.hsg.query import QueryExecutor
from services.reasoner.parsing import InstructionParser
from shared.schemas import ObjectClass, QueryRequest
from tests.unit.memory.street import NAMES as STREET_NAMES
from tests.unit.memory.street import node_at, street

PARSER = InstructionParser()
NAMES = ["Hollybush Lane", "Fenwick Street", "Ashdown Library", "Marlow Close"]


def relation_filters(text: str) -> list[dict[str, Any]]:
    chain = [op.json_dict() for op in PARSER.parse(text, NAMES).parsed.op_chain]
    return [op["kwargs"] for op in chain if op["method"] == "filter_by_relation"]


def in_front_of_objects(text: str) -> list[dict[str, Any]]:
    return [kw for kw in relation_filters(text) if kw["relation"] == "in_front_of" and "landmark" not in kw]


@pytest.mark.parametrize(
    ("text", "colour"),
    [
        ("A silver hatchback waiting in front of a bungalow on Marlow Close.", None),
        ("The van that sits just outside the cottage on Fenwick Street.", None),
        ("There's a blue car right out front of a detached grey house along Hollybush Lane.", "gray"),
        ("On Hollybush Lane, a dark car stopped before the front of a white home.", "white"),
    ],
)
def test_a_vehicle_in_front_of_a_house_is_in_front_of_that_object(text: str, colour: str | None) -> None:
    (got,) = in_front_of_objects(text)
    assert got["object_class"] == "building" and got.get("color") == colour


def test_the_driveway_reading_stays_beside_it() -> None:
    kws = relation_filters("The red car in the driveway in front of a brown-roofed house on Marlow Close.")
    assert {"relation": "adjacent_to", "object_class": "building"} in kws  # on the drive: next to it
    # and between it and its road; the roof colour is the house's (a reference's), not the car's
    assert {"relation": "in_front_of", "object_class": "building", "color": "brown"} in kws


def test_a_named_landmark_keeps_its_own_in_front_of() -> None:
    assert {"relation": "in_front_of", "landmark": "Ashdown Library"} in relation_filters(
        "The car parked in front of Ashdown Library."
    )
    assert in_front_of_objects("The car parked in front of Ashdown Library.") == []


@pytest.mark.parametrize(
    "text",
    [
        # what stands at a building target's front is not the target in front of a building
        "A semi-detached house on Hollybush Lane with two tall trees in front of the building.",
        # a vehicle's front is its heading, which an outline does not give: near it
        "A white van in front of a black car on Fenwick Street.",
    ],
)
def test_no_facade_reading_where_the_reference_has_no_front_to_read(text: str) -> None:
    assert in_front_of_objects(text) == []


def test_parse_to_query_picks_the_car_before_the_grey_house_not_the_one_next_door() -> None:
    """On the hand-built street both silver cars stand on drives off Portland Lane; the one before
    the grey-roofed house is the target (the other is before a brown one, 22 m along)."""
    g = street()
    text = "The silver car parked just outside a grey house on Portland Lane."
    chain = PARSER.parse(text, STREET_NAMES).parsed.op_chain
    r = QueryExecutor(g).run(QueryRequest(chain=chain, relax=True, uav_position=(200.0, 300.0)))
    assert r.node_id == node_at(g, 146.0, 112.5, ObjectClass.CAR)
