"""Counts along a road from its end or corner (no landmark names where they start) reach the chain as
``select_ordinal(from_side='end'|'corner', along=<road>)``; a count of a house the target vehicle
stands at counts the houses and then takes the vehicle at the one counted.

The sentences are written for this file (none is taken from the real CityNav texts or the world
generator's phrase banks).
"""

from __future__ import annotations

from typing import Any

import pytest

from services.reasoner.parsing import InstructionParser
from services.reasoner.parsing.parser import KnownLandmark
from shared.schemas.query import OpMethod, bind_chain
from shared.schemas.vocab import Relation

PARSER = InstructionParser()
NAMES = [
    KnownLandmark("Hollybush Lane", road=True),
    KnownLandmark("Fenwick Street", road=True),
    KnownLandmark("Greggs", road=False),
]


def _ops(text: str) -> list[dict[str, Any]]:
    return [op.json_dict() for op in PARSER.parse(text, NAMES).parsed.op_chain]


def _count(text: str) -> dict[str, Any]:
    counts = [op["kwargs"] for op in _ops(text) if op["method"] == OpMethod.SELECT_ORDINAL.value]
    assert len(counts) == 1, text
    found: dict[str, Any] = counts[0]
    return found


@pytest.mark.parametrize(
    ("text", "position"),
    [
        ("Find the last house along Hollybush Lane, it has a flat roof.", 1),
        ("It is the final bungalow on Hollybush Lane.", 1),
        ("A red-roofed home: the second to last one down Hollybush Lane.", 2),
        ("The last but one house on Hollybush Lane.", 2),
        ("The penultimate cottage on Hollybush Lane, near a hedge.", 2),
        ("Third from last building on Hollybush Lane.", 3),
    ],
)
def test_the_last_on_a_road_is_counted_from_its_end(text: str, position: int) -> None:
    assert _count(text) == {"position": position, "from_side": "end", "along": "Hollybush Lane"}


@pytest.mark.parametrize(
    "text",
    [
        "The fourth house from the far end of Hollybush Lane.",
        "On Hollybush Lane, the fourth house from the end of the road.",
        "The grey house on Hollybush Lane, fourth from the dead end.",
    ],
)
def test_a_count_from_the_end_of_a_road_runs_along_it(text: str) -> None:
    assert _count(text) == {"position": 4, "from_side": "end", "along": "Hollybush Lane"}


@pytest.mark.parametrize(
    "text",
    [
        "The first house at the corner of Hollybush Lane.",
        "It is the 2nd house from the junction of Hollybush Lane.",
        "A detached house, the first one on the corner of Hollybush Lane.",
    ],
)
def test_a_count_from_a_road_corner_without_the_other_road_runs_along_the_named_one(text: str) -> None:
    c = _count(text)
    assert (c["from_side"], c["along"]) == ("corner", "Hollybush Lane") and c["position"] in (1, 2)


@pytest.mark.parametrize(
    "text",
    [
        "The first house at the corner of Hollybush Lane and Fenwick Street.",
        "The third house on Hollybush Lane from the corner with Fenwick Street.",
    ],
)
def test_a_corner_of_two_named_roads_still_counts_from_the_other_road(text: str) -> None:
    c = _count(text)
    assert c.get("from_landmark") == "Fenwick Street" and "from_side" not in c


def test_a_vehicle_at_a_counted_house_counts_the_houses_then_takes_the_vehicle() -> None:
    ops = _ops("The silver van parked outside the third house from the end of Hollybush Lane.")
    methods = [op["method"] for op in ops]
    k = methods.index("select_ordinal")
    assert ops[k - 2] == {"method": "filter_by_class", "args": ["building"], "kwargs": {}}
    assert ops[k]["kwargs"] == {"position": 3, "from_side": "end", "along": "Hollybush Lane"}
    assert ops[k + 1]["method"] == "get_child_nodes" and ops[k + 2]["args"] == ["van_truck"]
    assert {"method": "filter_by_attribute", "args": ["color", "silver"], "kwargs": {}} in ops[k + 2 :]


def test_a_count_in_a_row_or_with_no_road_is_no_road_count() -> None:
    counts = [
        op["kwargs"] for op in _ops("The second to last car in the row by Greggs.") if op["method"] == "select_ordinal"
    ]
    assert counts and all(c.get("from_side") not in ("end", "corner") for c in counts)
    d = PARSER.parse("The second house from the end of the terrace near Greggs.", NAMES)
    assert Relation.ORDINAL in {u.relation for u in d.unused}


def test_the_chains_bind() -> None:
    for text in ("The last house along Hollybush Lane.", "The first house at the corner of Hollybush Lane."):
        bind_chain(PARSER.parse(text, NAMES).parsed.op_chain)


@pytest.mark.parametrize(
    "text",
    [
        "The fourth bungalow on the right side of Hollybush Lane, with a hedge.",
        "It's the 4th house along Hollybush Lane.",
    ],
)
def test_a_count_on_a_road_that_names_no_origin_starts_where_one_enters_the_road(text: str) -> None:
    assert _count(text) == {"position": 4, "from_side": "corner", "along": "Hollybush Lane"}


def test_a_named_origin_or_an_extreme_wins_over_the_default() -> None:
    assert _count("The fourth house on Hollybush Lane from Fenwick Street.").get("from_landmark") == "Fenwick Street"
    assert _count("The second bottom house on Hollybush Lane.").get("from_side") is None
