"""Relations read by structure and meaning: the same relation said in other words gives the same
chain. Every sentence here is written for this file (none is taken from the real CityNav texts, the
world generator's phrase banks or the paraphrase bench's fixture).
"""

from __future__ import annotations

from typing import Any

import pytest

from services.reasoner.parsing import InstructionParser

PARSER = InstructionParser()
NAMES = ["Hollybush Lane", "Fenwick Street", "Greggs", "Ashdown Library", "Marlow Close"]


def chain(text: str, names: list[str] = NAMES) -> list[dict[str, Any]]:
    return [op.json_dict() for op in PARSER.parse(text, names).parsed.op_chain]


def filters(text: str) -> set[tuple[str, str]]:
    """(relation, landmark or object class) of every filter_by_relation."""
    return {
        (op["kwargs"]["relation"], op["kwargs"].get("landmark") or op["kwargs"].get("object_class", ""))
        for op in chain(text)
        if op["method"] == "filter_by_relation"
    }


# --- the road a target is on ------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "The silver car waiting in front of a cottage on Hollybush Lane.",
        "A silver car stopped next to the bungalow on Hollybush Lane.",
    ],
)
def test_in_front_of_or_beside_a_house_on_a_road_is_on_that_road(text: str) -> None:
    ops = chain(text)
    children = next(op for op in ops if op["method"] == "get_child_nodes")
    assert ops[0]["args"] == ["Hollybush Lane"]
    assert set(children["kwargs"]["relation_type"]) <= {"contains", "adjacent_to"}
    assert not {("in_front_of", "Hollybush Lane"), ("adjacent_to", "Hollybush Lane")} & filters(text)


def test_behind_the_houses_on_a_road_is_still_behind() -> None:
    assert ("behind", "Hollybush Lane") in filters("The shed behind the cottages on Hollybush Lane.")


@pytest.mark.parametrize(
    "text",
    [
        "A cottage sitting on the bend of Hollybush Lane.",
        "A cottage found along the street called Hollybush Lane.",
        "The cottage in the curve of Hollybush Lane.",
        "The cottage on the verge of the Hollybush Lane road.",
    ],
)
def test_a_phrase_naming_a_stretch_of_the_road_is_the_road(text: str) -> None:
    assert ("fronts", "Hollybush Lane") in filters(text)


def test_a_road_as_subject_is_the_road_the_target_fronts() -> None:
    text = "A flat-roofed block. Fenwick Street is in front of it and Greggs is to the right of the block."
    got = filters(text)
    assert ("fronts", "Fenwick Street") in got and ("west_of", "Greggs") in got
