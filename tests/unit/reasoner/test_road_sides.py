"""Which side of a road: one meaning, however the side phrase is tied to the road.

The sentences are written for this file (none is taken from the real CityNav texts or the world
generator's phrase banks).
"""

from __future__ import annotations

import pytest

from services.reasoner.parsing import InstructionParser, KnownLandmark

PARSER = InstructionParser()
COMPASS = {f"{d}_of" for d in ("north", "south", "east", "west", "northeast", "northwest", "southeast", "southwest")}
KNOWN = [KnownLandmark("Hollybush Lane", True), KnownLandmark("Greggs", False), KnownLandmark("Fenwick Street", True)]


def side_filters(text: str) -> set[tuple[str, str]]:
    """The compass-side filters of the chain: (relation, landmark)."""
    out = set()
    for op in PARSER.parse(text, KNOWN).parsed.op_chain:
        kw = op.kwargs
        if op.method == "filter_by_relation" and kw.get("landmark") and kw.get("relation") in COMPASS:
            out.add((str(kw["relation"]), str(kw["landmark"])))
    return out


WEST = [
    "The grey house on the left side of Hollybush Lane.",
    "The grey house situated at the left-hand side of the road named Hollybush Lane.",
    "The grey house on the left along Hollybush Lane.",
    "The grey house on the left lane of Hollybush Lane.",
    "The grey house along Hollybush Lane on the left side.",
    "The grey house on Hollybush Lane, on the left.",
    "The grey house at the far end of Hollybush Lane. It is on the left side of the road.",
    "The grey house to the left of the sharp bend of Hollybush Lane.",
    "With the tight curve of Hollybush Lane on the right, it is the grey house.",
    "The grey house on the western side of Hollybush Lane.",
]


@pytest.mark.parametrize("text", WEST)
def test_every_wording_of_a_road_side_is_one_filter(text: str) -> None:
    assert side_filters(text) == {("west_of", "Hollybush Lane")}


def test_a_side_of_something_else_is_not_the_roads() -> None:
    got = side_filters("The grey house along Hollybush Lane to the left of the blue car.")
    assert ("west_of", "Hollybush Lane") not in got


def test_a_count_from_one_end_is_not_a_side() -> None:
    got = side_filters("The fifth house from the very right of Hollybush Lane, on the north side of the road.")
    assert got == {("north_of", "Hollybush Lane")}


def test_the_road_is_the_one_named_last() -> None:
    text = "The grey house near Greggs on Fenwick Street. It stands on the south side of the street."
    assert side_filters(text) == {("south_of", "Fenwick Street")}


def test_a_with_phrase_naming_something_else_keeps_the_side() -> None:
    got = side_filters("A house with a red roof along Hollybush Lane on the right side.")
    assert got == {("east_of", "Hollybush Lane")}
