"""Three readings by phrase structure: a reference object's colour, colour words that are nouns or
names, and partitives ("a row of tall trees").

Every sentence is written for this file (none from the real CityNav texts, the generator's phrase
banks or the paraphrase fixture).
"""

from __future__ import annotations

from typing import Any

import pytest

from services.reasoner.parsing import InstructionParser
from services.reasoner.parsing.colour_heads import NOT_A_COLOUR, mark_colour_nouns
from services.reasoner.parsing.text import normalize, tokenize
from shared.schemas import ObjectClass
from shared.schemas.vocab import Color, Relation

PARSER = InstructionParser()
NAMES = ["Quarry Lane", "Beckett Street"]


def relation_filters(text: str) -> list[dict[str, Any]]:
    chain = [op.json_dict() for op in PARSER.parse(text, NAMES).parsed.op_chain]
    return [op["kwargs"] for op in chain if op["method"] == "filter_by_relation"]


def marked(text: str) -> list[str]:
    norm = normalize(text)
    return [w.removesuffix(NOT_A_COLOUR) for w in mark_colour_nouns(tokenize(norm), norm) if w.endswith(NOT_A_COLOUR)]


# --- 1. the colour of a reference object ----------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "colour"),
    [
        ("A silver hatchback waiting outside a green-roofed cottage on Quarry Lane.", "green"),
        ("The black van stopped in front of a bungalow with a red roof.", "red"),
        ("A small white car just in front of the slate-grey roofed terrace.", "gray"),
        ("The blue estate car in front of a house whose roof is brown.", "brown"),
    ],
)
def test_a_reference_buildings_roof_is_its_colour_in_the_chain(text: str, colour: str) -> None:
    fronts = [k for k in relation_filters(text) if k.get("relation") == "in_front_of" and "landmark" not in k]
    assert fronts and fronts[0]["object_class"] == "building" and fronts[0].get("color") == colour


def test_a_reference_roof_is_not_the_target_vehicles_roof() -> None:
    d = PARSER.parse("A maroon saloon parked before a white-roofed cottage.", NAMES)
    assert d.parsed.target.object_class is ObjectClass.CAR
    assert d.parsed.target.colors == [Color.DARK_RED]
    assert d.roof_colors == () and "roof" not in d.parsed.target.attributes


def test_a_reference_building_of_one_body_colour_keeps_it() -> None:
    kws = relation_filters("A grey car right beside the red-brick warehouse.")
    assert {"relation": "adjacent_to", "object_class": "building", "color": "red"} in kws


def test_a_colour_after_the_reference_that_names_no_part_is_another_objects() -> None:
    d = PARSER.parse("The white van next to a house with a blue car in the drive.", NAMES)
    house = next(s for s in d.parsed.surroundings if s.object_class is ObjectClass.BUILDING)
    assert house.colors == []


# --- 2. colour words that are no colour ---------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "nominal"),
    [
        ("A hatchback parked by the bowling green near Beckett Street.", ["green"]),
        ("The cottage facing the village green.", ["green"]),
        ("The car park behind the White Hart inn.", ["white"]),
        ("A van parked halfway along Red Cross Lane.", ["red"]),
        ("Next to the cricket green, the tall black car.", ["green"]),
    ],
)
def test_a_colour_word_that_heads_its_phrase_or_names_something_is_marked(text: str, nominal: list[str]) -> None:
    assert marked(text) == nominal


@pytest.mark.parametrize(
    "text",
    [
        "The car is dark green.",
        "A red and a white car side by side.",
        "An old red bungalow.",
        "The Black car on the corner.",  # a capital alone is no name
        "A smaller Green Building with a brownish Red Roof.",
        "The house is painted white.",
        "A van, white, outside the shop.",
        "THE WHITE CAR NEXT TO THE GREY VAN",
    ],
)
def test_a_colour_modifying_its_head_or_said_of_it_stays_a_colour(text: str) -> None:
    assert marked(text) == []


def test_a_name_gives_its_building_no_colour() -> None:
    d = PARSER.parse("The grey car in the car park of the White Hart inn.", NAMES)
    assert d.parsed.target.colors == [Color.GRAY]
    assert all(s.colors == [] for s in d.parsed.surroundings)


def test_a_compound_noun_colours_nothing_before_it() -> None:
    d = PARSER.parse("The tall house by the bowling green is white.", NAMES)
    assert Color.GREEN not in d.parsed.target.colors


# --- 3. partitives ---------------------------------------------------------------------------------


def _around(text: str) -> list[tuple[ObjectClass, Relation | None]]:
    return [(s.object_class, s.relation) for s in PARSER.parse(text, NAMES).parsed.surroundings]


def test_of_after_a_partitive_is_no_inside_cue() -> None:
    assert _around("The red hatchback parked beside a row of tall trees.") == [
        (ObjectClass.TREE_VEGETATION, Relation.NEXT_TO)
    ]
    assert _around("The silver car behind a long line of parked vans.") == [(ObjectClass.VAN_TRUCK, Relation.BEHIND)]
    assert (ObjectClass.BUILDING, Relation.NEXT_TO) in _around("A white van next to a pair of grey semis.")


def test_a_vehicle_in_a_row_of_others_is_in_their_row() -> None:
    kws = relation_filters("The grey car in a row of parked white cars.")
    assert {"relation": "same_row", "object_class": "car", "color": "white"} in kws


def test_the_head_of_a_partitive_target_is_the_plural_after_of() -> None:
    d = PARSER.parse("A pair of houses with slate roofs next to a yellow car.", NAMES)
    assert d.parsed.target.object_class is ObjectClass.BUILDING


def test_an_ordinal_before_an_object_in_a_line_counts_objects_not_rows() -> None:
    spec = PARSER.parse("The third car in a line of parked cars on Beckett Street.", NAMES).spec
    assert spec is not None and spec.row is None
    assert spec.ordinal is not None and spec.ordinal.position == 3 and spec.ordinal.unit == "object"
    still = PARSER.parse("The white car in the third row of the car park.", NAMES).spec
    assert still is not None and still.row is not None and still.row.position == 3
