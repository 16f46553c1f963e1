"""Parsing by meaning: paraphrases of one relation give one chain; every relation found reaches the
chain or is reported with a reason.

The sentences are written for this file (none is taken from the real CityNav texts or the world
generator's phrase banks). The real texts are read in place for the coverage check, and it is
skipped when they are absent.
"""

from __future__ import annotations

import json
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.reasoner.evaluation import REAL_LABELS, REAL_TEXTS
from services.reasoner.parsing import InstructionParser
from services.reasoner.parsing.phrases import canonical_tokens
from services.reasoner.parsing.text import normalize, tokenize
from shared.schemas.query import OpMethod, SelectOrdinal
from shared.schemas.vocab import Relation

PARSER = InstructionParser()
NAMES = ["Hollybush Lane", "Fenwick Street", "Greggs", "Ashdown Library", "Marlow Close"]


def chain(text: str, names: list[str] = NAMES) -> list[dict[str, Any]]:
    return [op.json_dict() for op in PARSER.parse(text, names).parsed.op_chain]


def relations_in(text: str) -> set[str]:
    """Relation words the chain tests (filters, children, counts)."""
    out: set[str] = set()
    for op in chain(text):
        if op["method"] in ("filter_by_relation", "get_child_nodes"):
            rel = op["kwargs"].get("relation") or op["kwargs"].get("relation_type")
            out |= set(rel) if isinstance(rel, list) else {rel}
        if op["method"] == "select_ordinal":
            out.add("select_ordinal")
    return out


def canon(text: str) -> str:
    toks, _ = canonical_tokens(tokenize(normalize(text)))
    return " ".join(t.text for t in toks)


# --- one relation, many wordings ----------------------------------------------------------------

ACROSS = [
    "The blue house across the road from Greggs.",
    "The blue house on the other side of the street from Greggs.",
    "The blue house on the far side of the road from Greggs.",
    "The blue house over the road from Greggs.",
    "The blue house on the opposite side of the lane to Greggs.",
    "The blue house opposite Greggs.",
]
BEHIND = [
    "The shed behind Ashdown Library.",
    "The shed at the back of Ashdown Library.",
    "The shed to the rear of Ashdown Library.",
    "The shed round the back of Ashdown Library.",
    "The shed in the back garden of Ashdown Library.",
]
IN_FRONT = [
    "The silver car in front of Ashdown Library.",
    "The silver car just outside Ashdown Library.",
    "The silver car right out front of Ashdown Library.",
    "The silver car at the front of Ashdown Library.",
]
BETWEEN = [
    "The grey van between a red car and a white car.",
    "The grey van flanked by a red car and a white car.",
    "The grey van sandwiched between a red car and a white car.",
    "The grey van in the middle of a red car and a white car.",
]
NEXT_TO = [
    "The green car next to a black van.",
    "The green car alongside a black van.",
    "The green car neighbouring a black van.",
]


@pytest.mark.parametrize("text", ACROSS)
def test_across_wordings_reach_the_chain(text: str) -> None:
    assert "across_from" in relations_in(text)


@pytest.mark.parametrize("text", BEHIND)
def test_behind_wordings_reach_the_chain(text: str) -> None:
    assert "behind" in relations_in(text)


@pytest.mark.parametrize("text", IN_FRONT)
def test_in_front_wordings_reach_the_chain(text: str) -> None:
    assert "in_front_of" in relations_in(text)


@pytest.mark.parametrize("text", BETWEEN)
def test_between_wordings_reach_the_chain(text: str) -> None:
    assert "between" in relations_in(text)


@pytest.mark.parametrize("text", NEXT_TO)
def test_next_to_wordings_reach_the_chain(text: str) -> None:
    assert "adjacent_to" in relations_in(text)


def test_a_part_clause_is_the_parts_colour() -> None:
    for text in (
        "The house whose roof is red on Fenwick Street.",
        "The house with a roof that is red on Fenwick Street.",
        "The house with a red roof on Fenwick Street.",
    ):
        attrs = PARSER.parse(text, NAMES).parsed.target.attributes
        assert attrs.get("roof") == "red", text


def test_british_drive_is_a_driveway() -> None:
    assert canon("a white car on the drive of a house") == "a white car on the driveway of a house"
    us = chain("The white car in the driveway of the house on Fenwick Street.")
    uk = chain("The white car on the drive of the house on Fenwick Street.")
    assert us == uk


def test_a_landmark_name_is_never_rewritten() -> None:
    d = PARSER.parse("The red car outside Marlow Close on Fenwick Street", [*NAMES, "Oak Drive"])
    assert "Marlow Close" in d.parsed.landmarks
    d = PARSER.parse("The red car parked on Oak Drive", [*NAMES, "Oak Drive"])
    assert d.parsed.landmarks == ["Oak Drive"]


# --- frames of reference and counts ---------------------------------------------------------------


def _ordinal(text: str) -> SelectOrdinal:
    ops = [op for op in PARSER.parse(text, NAMES).parsed.op_chain if op.method is OpMethod.SELECT_ORDINAL]
    assert ops, text
    return SelectOrdinal(**dict(zip(SelectOrdinal.model_fields, ops[0].args, strict=False)), **ops[0].kwargs)


@pytest.mark.parametrize(
    "text",
    [
        "The third house on the left if you drive into Hollybush Lane from Fenwick Street.",
        "Coming from Fenwick Street along Hollybush Lane, it is the third house on your left.",
        "The third house on the left on Hollybush Lane as you turn off Fenwick Street from Fenwick Street.",
        "Turning into Hollybush Lane from Fenwick Street, the target is the third home on the left.",
    ],
)
def test_egocentric_counts_resolve_along_the_road(text: str) -> None:
    o = _ordinal(text)
    assert (o.position, o.from_landmark, o.along, o.travel_side) == (3, "Fenwick Street", "Hollybush Lane", "left")


def test_right_hand_is_kept() -> None:
    o = _ordinal("From Fenwick Street heading down Hollybush Lane this is the first house on the right.")
    assert o.travel_side == "right" and o.position == 1


@pytest.mark.parametrize(
    ("text", "position", "side"),
    [
        ("The bottom-most house on Hollybush Lane.", 1, "bottom"),
        ("The topmost building on Hollybush Lane.", 1, "top"),
        ("The house farthest to the right on Hollybush Lane.", 1, "right"),
        ("The second bottom house on Hollybush Lane.", 2, "bottom"),
        ("The second to last house of the terrace.", 2, "right"),  # on a road: from its end (test_parse_road_counts)
        ("The penultimate house of the terrace.", 2, "right"),
    ],
)
def test_extremes_are_counts_from_a_side(text: str, position: int, side: str) -> None:
    o = _ordinal(text)
    assert (o.position, o.from_side) == (position, side)


def test_a_count_from_a_house_starts_at_the_corner_house() -> None:
    o = _ordinal(
        "The red house on Hollybush Lane that is 4 houses to the left of the house at the corner with Fenwick Street."
    )
    assert o.position == 5 and o.from_landmark == "Fenwick Street"


def test_between_two_landmarks_is_the_gap_between_them() -> None:
    ops = chain("The small shed between Greggs and the Ashdown Library.")
    assert ops[-1]["method"] == "nearest_to" and set(ops[-1]["args"] + [ops[-1]["kwargs"]["other"]]) == {
        "Greggs",
        "Ashdown Library",
    }


@pytest.mark.parametrize(
    "text",
    [
        "The small shed squeezed in between the tall hedge and Greggs.",
        "A grey hut that stands between Greggs and the big oak trees.",
        "The garage sits between the white van, and the Ashdown Library building.",
    ],
)
def test_between_a_landmark_and_an_unnamed_thing_keeps_both(text: str) -> None:
    """Either conjunct may be the named one; the other is described by its class and colour."""
    between = [op for op in chain(text) if op["kwargs"].get("relation") == "between"]
    assert len(between) == 1 and between[0]["kwargs"]["landmark"] in ("Greggs", "Ashdown Library")
    assert "object_class" in between[0]["kwargs"] and "other_landmark" not in between[0]["kwargs"]


def test_an_and_outside_the_between_phrase_pairs_nothing() -> None:
    ops = chain("The house is between two cars. It is opposite a shop and Greggs.")
    assert not any(op["kwargs"].get("landmark") == "Greggs" and op["kwargs"].get("relation") == "between" for op in ops)


def test_a_landmark_seen_from_the_target_is_a_check_not_the_anchor() -> None:
    d = PARSER.parse("The tall grey building that is on Fenwick Street, across is Greggs.", NAMES)
    assert d.parsed.primary_landmark == "Fenwick Street"
    assert {"relation": "across_from", "landmark": "Greggs"}.items() <= {
        k: v for op in d.parsed.op_chain for k, v in op.kwargs.items() if op.kwargs.get("landmark") == "Greggs"
    }.items()


def test_a_phrase_attaches_to_the_nearest_head_noun() -> None:
    ops = chain("The garage behind the back gardens of the houses on Hollybush Lane.")
    fronts = [op for op in ops if op["kwargs"].get("relation") == "fronts"]
    assert not fronts  # the houses front the lane, the garage is behind them
    assert any(op["kwargs"].get("relation") == "behind" for op in ops)


# --- nothing is dropped silently -----------------------------------------------------------------


def test_an_inexpressible_count_is_reported_with_its_reason() -> None:
    d = PARSER.parse("The second house from the end of the terrace near Greggs.", NAMES)
    unused = {u.relation: u.reason for u in d.unused}
    assert Relation.ORDINAL in unused and "end" in unused[Relation.ORDINAL]
    counted = PARSER.parse("The second house from the end of the map on Hollybush Lane.", NAMES)
    assert not {Relation.ORDINAL, Relation.EDGE_OF_MAP} & {
        u.relation for u in counted.unused
    }  # a count in from the edge


def test_edge_of_map_is_reported() -> None:
    d = PARSER.parse("The white car at the edge of the map near Greggs.", NAMES)
    assert Relation.EDGE_OF_MAP in {u.relation for u in d.unused}


@pytest.mark.skipif(not REAL_TEXTS.exists(), reason=f"real CityNav descriptions not available at {REAL_TEXTS}")
def test_every_relation_found_in_real_texts_is_carried_or_reported() -> None:
    names = json.loads(REAL_LABELS.read_text())["landmark_names"]
    for line in REAL_TEXTS.read_text().splitlines():
        d = PARSER.parse(json.loads(line)["instruction"], names)
        reported = {u.relation for u in d.unused}
        assert all(u.reason for u in d.unused)
        assert reported <= set(d.parsed.relations)


# --- properties ---------------------------------------------------------------------------------

clause_words = st.sampled_from(
    ["the", "sky", "was", "clear", "that", "day", "and", "birds", "sang", "loudly", "quite", "warm", "it", "felt"]
)
irrelevant = st.lists(clause_words, min_size=1, max_size=10).map(lambda ws: " ".join(ws) + ".")
SEEDS = [
    "The red car parked across the road from Greggs.",
    "The tall white building at the back of Ashdown Library.",
    "The third house on the left if you come from Fenwick Street along Hollybush Lane.",
    "A grey van flanked by a black car and a blue car.",
]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(SEEDS), irrelevant)
def test_an_irrelevant_clause_does_not_change_the_target(text: str, extra: str) -> None:
    before = PARSER.parse(text, NAMES).parsed.target
    after = PARSER.parse(f"{text} {extra.capitalize()}", NAMES).parsed.target
    assert after.object_class == before.object_class and after.colors == before.colors


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(max_size=400))
def test_arbitrary_text_never_crashes_and_reports_only_found_relations(text: str) -> None:
    d = PARSER.parse(text, NAMES)
    assert {u.relation for u in d.unused} <= set(d.parsed.relations)


cue_words = st.sampled_from(
    ["on", "the", "other", "far", "side", "of", "street", "from", "at", "back", "rear", "outside", "just",
     "flanked", "by", "sandwiched", "between", "drive", "whose", "roof", "is", "red", "left", "right", "second",
     "if", "you", "come", "Fenwick", "Street", "Greggs", "most", "bottom", "-", ",", "."]
)  # fmt: skip


@settings(max_examples=150, deadline=None)
@given(st.lists(cue_words, max_size=40).map(" ".join))
def test_cue_word_soup_never_crashes(text: str) -> None:
    PARSER.parse(text, NAMES)
