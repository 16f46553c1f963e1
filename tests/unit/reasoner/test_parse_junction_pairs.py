"""Two roads joined into one place by the sentence's structure, and a corner kept when another
landmark is the anchor. Phrasings are written for this file (none from the world generator's phrase
banks or the real CityNav texts).

* the pair is the subject of a meeting verb ("where A and B intersect");
* the complement of a junction noun a few words before it ("the crossing point of the two roads
  called A and B");
* the object of a place preposition ("on A and B", "at the A/B");
* "next to the library, on the corner of A and B": the library's neighbours, nearest to the corner.
"""

from __future__ import annotations

from typing import Any

import pytest

from services.reasoner.parsing import InstructionParser
from services.reasoner.parsing.parser import KnownLandmark

PARSER = InstructionParser()
NAMES = [
    KnownLandmark("Elm Way", road=True),
    KnownLandmark("Oak Road", road=True),
    KnownLandmark("Ashdown Library", road=False),
]


def _ops(text: str) -> list[dict[str, Any]]:
    return [op.json_dict() for op in PARSER.parse(text, NAMES).parsed.op_chain]


def _ends_at_the_corner(ops: list[dict[str, Any]]) -> bool:
    final = ops[-1]
    return final["method"] == "nearest_to" and {final["args"][0], final["kwargs"].get("other")} == {
        "Elm Way",
        "Oak Road",
    }


@pytest.mark.parametrize(
    "text",
    [
        "A tall grey house close to where Elm Way and Oak Road intersect.",
        "The red-roofed house standing at the crossing point of the two roads called Elm Way and Oak Road.",
        "A small white house on Oak Road and Elm Way, with a hedge in front.",
        "The bungalow at the Elm Way/Oak Road, its roof dark grey.",
    ],
)
def test_two_roads_joined_by_the_phrase_are_the_corner_the_chain_ends_at(text: str) -> None:
    assert _ends_at_the_corner(_ops(text))


@pytest.mark.parametrize(
    "text",
    [
        "A green car on Elm Way and a blue van on Oak Road; the target is the green car.",
        "A house on Elm Way with a white door, a short walk from Oak Road.",
        "A brick house on Elm Way. Oak Road is further away.",
    ],
)
def test_two_roads_that_the_phrase_keeps_apart_are_no_corner(text: str) -> None:
    assert not _ends_at_the_corner(_ops(text))


def test_a_corner_said_beside_another_anchor_still_picks_the_final_candidate() -> None:
    ops = _ops("The white house beside Ashdown Library, right on the corner of Elm Way and Oak Road.")
    assert ops[0]["method"] == "get_geonode_by_name" and ops[0]["args"] == ["Ashdown Library"]
    assert _ends_at_the_corner(ops)
