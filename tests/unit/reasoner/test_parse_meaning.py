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


# --- paraphrase families: one meaning, one chain ----------------------------------------------


def same_chain(*texts: str, names: list[str] = NAMES) -> None:
    first = chain(texts[0], names)
    for t in texts[1:]:
        assert chain(t, names) == first, t


def test_a_colour_said_of_the_roof_in_a_clause_is_the_roof_colour() -> None:
    same_chain(
        "The bungalow on Hollybush Lane that has a slate-grey roof and a green car in its driveway.",
        "The bungalow on Hollybush Lane that has a roof which is slate-grey and a green car in its driveway.",
        "The bungalow on Hollybush Lane having a roof painted slate-grey and a green car in its driveway.",
    )
    d = PARSER.parse("The bungalow on Hollybush Lane that has a roof that is grey and a red car.", NAMES)
    assert d.parsed.target.attributes.get("roof") == "gray"


def test_a_car_outside_or_out_front_is_the_house_s_car() -> None:
    same_chain(
        "The cottage on Fenwick Street with a yellow car parked in front of it.",
        "The cottage on Fenwick Street with a yellow car parked outside.",
        "The cottage on Fenwick Street with a yellow car waiting out front.",
    )
    ops = chain("A slate-roofed cottage on Fenwick Street. A yellow car stands out front.")
    assert {"relation": "with", "object_class": "vehicle", "color": "yellow"} in [op["kwargs"] for op in ops]


def test_by_the_side_of_and_a_neighbour_right_next_to_it_are_next_to() -> None:
    same_chain(
        "The green van on Fenwick Street next to a white car.",
        "The green van on Fenwick Street, by the side of a white car.",
        "The green van on Fenwick Street, with a white car right next to it.",
        "The green van on Fenwick Street, with a white car alongside it.",
    )


def test_one_on_each_side_is_between() -> None:
    same_chain(
        "On Fenwick Street, the silver car between a yellow van and a black car.",
        "On Fenwick Street, the silver car with a yellow van on one side and a black car on the other.",
        "On Fenwick Street, the silver car with a yellow van on one side and a black car on the other side.",
    )


def test_a_car_park_belonging_to_a_place_is_its_car_park() -> None:
    same_chain(
        "The blue car in the car park of Ashdown Library.",
        "The blue car in the car park belonging to Ashdown Library.",
        "The blue car in the parking lot used by Ashdown Library.",
    )


def test_along_a_side_of_a_road_is_on_it() -> None:
    same_chain(
        "On the west side of Hollybush Lane, the 4th cottage from Fenwick Street.",
        "Along the west side of Hollybush Lane, the 4th cottage from Fenwick Street.",
        "Down the west side of Hollybush Lane, the 4th cottage from Fenwick Street.",
    )


def test_a_house_facing_a_road_fronts_it() -> None:
    same_chain(
        "The tiled cottage on Hollybush Lane, 2nd from the corner with Fenwick Street.",
        "The tiled cottage facing Hollybush Lane, 2nd from the corner with Fenwick Street.",
        "The tiled cottage overlooking Hollybush Lane, 2nd from the corner with Fenwick Street.",
    )


def test_a_lane_or_column_of_a_car_park_is_a_row() -> None:
    same_chain(
        "The white car in the leftmost row of the Greggs car park, second from the south end.",
        "The white car in the leftmost lane of the Greggs car park, second from the south end.",
        "The white car in the leftmost column of the Greggs car park, second from the south end.",
    )
    same_chain(
        "The white car in the 2nd row from the east of the Greggs car park.",
        "The white car in the 2nd column from the east of the Greggs car park.",
    )


def test_a_lane_of_a_road_is_no_row() -> None:
    ops = chain("The grey van in the left lane of Hollybush Lane.")
    assert not any(op["method"] == "select_ordinal" for op in ops)
