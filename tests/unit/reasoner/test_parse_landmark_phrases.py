"""Relations to named landmarks through parts, bare prepositions and conjunctions.

The sentences are written for this file (none is taken from the real CityNav texts or the world
generator's phrase banks).
"""

from __future__ import annotations

from typing import Any

import pytest

from services.reasoner.parsing import InstructionParser, KnownLandmark

PARSER = InstructionParser()
KNOWN = [
    KnownLandmark("Hollybush Lane", True),
    KnownLandmark("Fenwick Street", True),
    KnownLandmark("Greggs", False),
    KnownLandmark("Ashdown Library", False),
]


def ops(text: str) -> list[tuple[str, dict[str, Any]]]:
    return [(str(op.method), dict(op.kwargs)) for op in PARSER.parse(text, KNOWN).parsed.op_chain]


def across_of(text: str) -> set[str]:
    """The landmarks the chain says the target is across from (filters, or children of the anchor)."""
    chain = PARSER.parse(text, KNOWN).parsed.op_chain
    out = {
        str(op.kwargs["landmark"])
        for op in chain
        if op.method == "filter_by_relation"
        and op.kwargs.get("relation") == "across_from"
        and op.kwargs.get("landmark")
    }
    first = chain[0].args[0] if chain and chain[0].method == "get_geonode_by_name" else None
    if any(op.method == "get_child_nodes" and "across_from" in (op.kwargs.get("relation_type") or []) for op in chain):
        out.add(str(first))
    return out


@pytest.mark.parametrize(
    "text",
    [
        "The tall grey building across the street from the short side of Greggs.",
        "The tall grey building across Greggs.",
        "The tall grey building across to Greggs.",
        "The tall grey building across another road from Greggs.",
        "The tall grey building, directly across from the long side of Greggs.",
    ],
)
def test_across_through_a_part_or_a_bare_preposition(text: str) -> None:
    assert across_of(text) == {"Greggs"}


def test_a_conjunct_shares_the_relation_before_it() -> None:
    got = across_of("The tall grey building on Hollybush Lane, across is Greggs and Ashdown Library.")
    assert got == {"Greggs", "Ashdown Library"}


def test_between_two_landmarks_through_a_part_of_the_second() -> None:
    text = "The small house between the Greggs building and the car park of Ashdown Library."
    pair = [kw for m, kw in ops(text) if m == "filter_by_relation" and kw.get("relation") == "between"]
    assert pair == [{"relation": "between", "landmark": "Greggs", "other_landmark": "Ashdown Library"}]


def test_across_from_a_corner_is_not_a_count_from_it() -> None:
    text = "A red car on Hollybush Lane. It is across from the intersection of Hollybush Lane and Fenwick Street."
    counts = [kw for m, kw in ops(text) if m == "select_ordinal"]
    assert counts == []
    assert "Fenwick Street" in across_of(text)


@pytest.mark.parametrize(
    "text",
    [
        "The white car with grey cars on either side.",
        "The white car. It has a grey car on both sides of it.",
        "The white car with a grey car at each side.",
    ],
)
def test_flanked_on_both_sides_is_between_two_of_them(text: str) -> None:
    between = [kw for m, kw in ops(text) if m == "filter_by_relation" and kw.get("relation") == "between"]
    assert len(between) == 1
    assert between[0]["color"] == between[0]["other_color"] == "gray"


def counts(text: str) -> list[dict[str, Any]]:
    out = []
    for op in PARSER.parse(text, KNOWN).parsed.op_chain:
        if op.method == "select_ordinal":
            kw = dict(op.kwargs)
            if op.args:
                kw.update(zip(("position", "from_side", "unit"), op.args, strict=False))
            out.append(kw)
    return out


@pytest.mark.parametrize(
    ("text", "position"),
    [
        ("A white house, the second house from the edge of the map off Hollybush Lane.", 2),
        ("A white house that is second from the border of the image, on Hollybush Lane.", 2),
        ("The grey house on Fenwick Street, third from the corner of the scene.", 3),
    ],
)
def test_a_count_from_the_edge_of_the_map(text: str, position: int) -> None:
    assert [(c["position"], c["from_side"]) for c in counts(text)] == [(position, "map_edge")]


@pytest.mark.parametrize(
    ("text", "side"),
    [
        ("On Hollybush Lane, it is the farthest building to the right with a red roof.", "right"),
        ("On Hollybush Lane, the furthest brown house on the left.", "left"),
        ("On Hollybush Lane, the house farthest to the north.", "north"),
    ],
)
def test_a_superlative_with_its_head_between_counts_from_that_side(text: str, side: str) -> None:
    assert [(c["position"], c["from_side"]) for c in counts(text)] == [(1, side)]


def landmarks_of(text: str, relation: str) -> set[str]:
    """The landmarks of the chain's ``relation`` filters."""
    return {
        str(kw["landmark"])
        for m, kw in ops(text)
        if m == "filter_by_relation" and kw.get("relation") == relation and kw.get("landmark")
    }


def behind_of(text: str) -> set[str]:
    return landmarks_of(text, "behind")


@pytest.mark.parametrize(
    "text",
    [
        "A white car parked in the rear car park of the shop called Greggs.",
        "A white car at the back side parking area of the building named Greggs.",
        "The small house next to Greggs that is at the back, with a red roof.",
        "The small house beside Greggs, which sits at the rear.",
    ],
)
def test_behind_through_a_rear_area_a_naming_phrase_or_a_relative_clause(text: str) -> None:
    assert behind_of(text) == {"Greggs"}


def end_of(text: str) -> set[str]:
    return landmarks_of(text, "at_end_of")


@pytest.mark.parametrize(
    ("text", "ends"),
    [
        ("The red house at the end of Hollybush Lane.", {"Hollybush Lane"}),
        ("The red house at the very end of Hollybush Lane, with a van in front.", {"Hollybush Lane"}),
        ("A blue car parked in a drive towards the end of Hollybush Lane.", {"Hollybush Lane"}),
        ("The red house, near the dead end of Hollybush Lane.", {"Hollybush Lane"}),
        ("The second red house from the end of Hollybush Lane.", set()),  # a count, not a place
        ("The red house at the north end of Hollybush Lane.", set()),  # a side of it
        ("The red house at the end of the Greggs car park.", set()),  # not a road
    ],
)
def test_at_the_end_of_a_road(text: str, ends: set[str]) -> None:
    assert end_of(text) == ends


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("The red car by the second-bottom grey house along Hollybush Lane.", (2, "bottom")),
        ("The grey car parked at the top of the car park of Greggs.", (1, "top")),
        ("The grey car at the bottom of the row of cars in front of Greggs.", (1, "bottom")),
    ],
)
def test_counts_from_a_side_in_other_words(text: str, want: tuple[int, str]) -> None:
    assert [(c["position"], c["from_side"]) for c in counts(text)] == [want]


@pytest.mark.parametrize(
    ("text", "origin"),
    [
        (
            "The blue house on Hollybush Lane that is 3 houses to the right of the house on Hollybush Lane"
            " that faces Greggs.",
            "Greggs",
        ),
        (
            "The blue house on Hollybush Lane, 4 houses along from the big house at the corner of Hollybush Lane"
            " and Fenwick Street.",
            "Fenwick Street",
        ),
    ],
)
def test_a_count_from_a_house_starts_where_that_house_stands(text: str, origin: str) -> None:
    assert [c.get("from_landmark") for c in counts(text)] == [origin]


def test_the_nth_house_after_a_road_is_counted_on_from_it() -> None:
    text = "Driving down Hollybush Lane towards Greggs, it is the second house on the right after Fenwick Street."
    (c,) = counts(text)
    assert (c["position"], c["from_landmark"], c.get("travel_side")) == (2, "Fenwick Street", "right")


def with_vehicle(text: str) -> list[dict[str, Any]]:
    return [kw for m, kw in ops(text) if m == "filter_by_relation" and kw.get("relation") == "with"]


@pytest.mark.parametrize(
    ("text", "colour"),
    [
        ("The grey house on Hollybush Lane. It has a blue car in front.", "blue"),
        (
            "The grey house on Hollybush Lane. There are two cars, one blue and one white, in front of this building.",
            None,
        ),
        ("The grey house on Hollybush Lane with a blue car parked in the front yard.", "blue"),
        ("The grey house on Hollybush Lane, with a blue car facing it.", "blue"),
        ("The grey house on Hollybush Lane. A blue car is parked at the front.", "blue"),
    ],
)
def test_a_vehicle_at_the_front_of_a_house_is_the_houses(text: str, colour: str | None) -> None:
    (got,) = with_vehicle(text)
    assert got["object_class"] == "vehicle" and got.get("color") == colour


def test_a_vehicle_in_front_of_another_building_is_not_the_targets() -> None:
    text = "The grey house on Hollybush Lane. There is a blue car in front of the building next to this building."
    assert with_vehicle(text) == []


def neighbours(text: str) -> list[dict[str, Any]]:
    return [
        kw
        for m, kw in ops(text)
        if m == "filter_by_relation" and kw.get("object_class") in ("car", "van_truck", "building", "vehicle")
    ]


@pytest.mark.parametrize(
    "text",
    [
        "The white car on Hollybush Lane, a red car parked diagonally next to it.",
        "The white car on Hollybush Lane. There is a red car parked on its left.",
        "The white car on Hollybush Lane with a red car in the same driveway.",
        "The white car on Hollybush Lane, with a red car parked behind it.",
    ],
)
def test_a_vehicle_said_beside_the_target_vehicle_is_its_neighbour(text: str) -> None:
    got = [kw for kw in neighbours(text) if kw.get("object_class") == "car"]
    assert len(got) == 1 and got[0]["color"] == "red" and got[0]["relation"] in ("adjacent_to", "near")


def test_a_building_neighbour_and_a_vehicle_neighbour_are_both_kept() -> None:
    text = "The white car parked in front of the grey house on Hollybush Lane, a red car parked next to it."
    got = {(kw["relation"], kw["object_class"], kw.get("color")) for kw in neighbours(text)}
    assert ("adjacent_to", "car", "red") in got and any(c == "building" for _, c, _ in got)
