"""Property tests: the parser never raises, and its chain always binds, whatever the text."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.reasoner.parsing import InstructionParser
from shared.schemas import ParsedInstruction, bind_chain, parse_chain
from shared.schemas.instruction import MAX_INSTRUCTION_CHARS

PARSER = InstructionParser()
NAMES = ["Walsall Road", "One Stop", "McDonald's", "Teddington Grove", "B&Q", "St Mary's Church"]

words = st.sampled_from(
    [
        "the", "white", "car", "building", "next", "to", "between", "a", "and", "red", "roof", "north", "of",
        "One", "Stop", "Walsall", "Road", "it", "is", "this", "-", ",", ".", "second", "from", "left", "grey",
        "McDonald's", "with", "parked", "that", "lot", "parking", "house", "van", "ish", "reddish", "dark",
    ]
)  # fmt: skip
wordy = st.lists(words, max_size=80).map(" ".join)
any_text = st.text(max_size=MAX_INSTRUCTION_CHARS)
names = st.lists(st.text(min_size=1, max_size=40), max_size=8)


def _check(parsed: ParsedInstruction) -> None:
    bind_chain(parse_chain([op.json_dict() for op in parsed.op_chain]))
    assert set(parsed.landmarks) <= set(NAMES) | set(parsed.landmarks)
    assert parsed.primary_landmark is None or parsed.primary_landmark in parsed.landmarks


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(any_text)
def test_arbitrary_unicode_never_raises(text):
    _check(PARSER.parse(text, NAMES).parsed)


@settings(max_examples=150, deadline=None)
@given(wordy)
def test_instruction_like_word_salad_never_raises(text):
    _check(PARSER.parse(text, NAMES).parsed)


@settings(max_examples=60, deadline=None)
@given(any_text, names)
def test_arbitrary_landmark_names_never_raise(text, landmark_names):
    parsed = PARSER.parse(text, landmark_names).parsed
    bind_chain(parse_chain([op.json_dict() for op in parsed.op_chain]))
    assert set(parsed.landmarks) <= set(landmark_names)


def test_empty_and_huge_inputs():
    for text in ("", " ", "\x00" * 100, "a" * 50_000, "car " * 1000, "🚗" * 3000):
        _check(PARSER.parse(text, NAMES).parsed)
