"""Rules found on the tuned voices' Localize failures, each with phrasings written for this file (none
taken from the world generator's phrase banks or the real CityNav texts).

* "where A meets B", "the A/B junction": both roads are the corner, so the chain ends at it.
* "from the Y end of X": a count from Y along X, the target on X's frontage.
* "(keep) Y behind you (going into X)": the traveller comes from Y, X is the road counted along.
* "the easternmost row": which row of a lot, not also which car of the row.
* "motor" is a car, "premises" a building.
"""

from __future__ import annotations

from typing import Any

import pytest

from services.reasoner.parsing import InstructionParser
from services.reasoner.parsing.parser import KnownLandmark
from services.reasoner.parsing.prototypes import phrase_before

PARSER = InstructionParser()
NAMES = [
    KnownLandmark("Elm Way", road=True),
    KnownLandmark("Oak Road", road=True),
    KnownLandmark("Priory Mews", road=True),
    KnownLandmark("Ashdown Library", road=False),
]


def _ops(text: str) -> list[dict[str, Any]]:
    return [op.json_dict() for op in PARSER.parse(text, NAMES).parsed.op_chain]


def _only(ops: list[dict[str, Any]], method: str) -> dict[str, Any]:
    found = [op for op in ops if op["method"] == method]
    assert len(found) == 1, ops
    return found[0]


@pytest.mark.parametrize(
    "text",
    [
        "A silver car on a drive along Elm Way, close to where Elm Way joins Oak Road.",
        "The blue car in a driveway on Elm Way, near the Elm Way/Oak Road junction.",
        "A red hatchback on the drive of a house on Elm Way right where Elm Way crosses Oak Road.",
    ],
)
def test_two_roads_that_meet_are_the_corner_the_chain_ends_at(text: str) -> None:
    final = _ops(text)[-1]
    assert final["method"] == "nearest_to" and {final["args"][0], final["kwargs"].get("other")} == {
        "Elm Way",
        "Oak Road",
    }


def test_a_landmark_after_meets_that_is_no_road_is_no_corner() -> None:
    final = _ops("The grey car on Elm Way, where the path meets Ashdown Library.")[-1]
    assert "other" not in final["kwargs"]


@pytest.mark.parametrize(
    "text",
    [
        "The white-roofed cottage third from the Oak Road end of Elm Way, on its north side.",
        "A bungalow, 3rd from the Oak Road end of Elm Way.",
    ],
)
def test_a_count_from_one_end_of_a_road_runs_along_that_road(text: str) -> None:
    ops = _ops(text)
    count = _only(ops, "select_ordinal")["kwargs"]
    assert (count["position"], count["from_landmark"], count.get("along")) == (3, "Oak Road", "Elm Way")
    assert ops[0]["args"] == ["Elm Way"]
    assert {"relation": "fronts", "landmark": "Elm Way"} in [op["kwargs"] for op in ops]


def test_a_road_behind_the_traveller_is_where_the_count_starts() -> None:
    ops = _ops("With Oak Road behind you as you drive into Elm Way, the house is the third on your left.")
    count = _only(ops, "select_ordinal")["kwargs"]
    assert (count["from_landmark"], count["along"], count["travel_side"], count["position"]) == (
        "Oak Road",
        "Elm Way",
        "left",
        3,
    )
    assert ops[0]["args"] == ["Elm Way"]  # the road counted along anchors the chain


def test_an_extreme_row_is_a_row_count_only() -> None:
    ops = _ops("The green car parked in the westernmost row of the Ashdown Library car park.")
    counts = [op for op in ops if op["method"] == "select_ordinal"]
    assert len(counts) == 1 and counts[0]["args"] == [1, "west", "row"]


@pytest.mark.parametrize(
    ("text", "cls"),
    [("A blue motor by Ashdown Library.", "car"), ("The flat-roofed premises beside Ashdown Library.", "building")],
)
def test_british_nouns_for_a_car_and_a_building(text: str, cls: str) -> None:
    assert {"method": "filter_by_class", "args": [cls], "kwargs": {}} in _ops(text)


def test_a_phrase_about_the_traveller_is_not_read_as_a_relation_by_meaning() -> None:
    """ "behind you going into X" is a frame of reference (where the traveller comes from), so the
    MiniLM reader must not turn it into "behind X"; "tucked in behind X" still is a phrase to read."""
    words = ["keep", "_", "behind", "you", "going", "into", "_"]
    assert phrase_before(words, 6) is None
    assert phrase_before(["the", "shed", "tucked", "in", "behind", "_"], 5) == (2, 5)


@pytest.mark.parametrize(
    "text",
    [
        "The silver car in the middle of the line of parked cars behind Ashdown Library.",
        "A black hatchback at the centre of the row of cars by Ashdown Library.",
    ],
)
def test_the_middle_of_a_row_is_its_middle_one_not_between(text: str) -> None:
    ops = _ops(text)
    assert _only(ops, "select_ordinal")["args"][:1] == ["middle"]
    assert not any(op["kwargs"].get("relation") == "between" for op in ops)
