"""Property tests of the op-chain validator: ``parse_chain`` + ``bind_chain`` raise ``ChainError`` or nothing.

Whatever arrives — arbitrary JSON, chain-shaped JSON with any methods and arguments, Unicode of any
kind, empty, huge, deeply nested or binary input — the validator either returns bound operations or
raises :class:`ChainError` naming a step inside the chain. Any other exception would become a 500 in
the memory service or a crash in the reasoner.
"""

from __future__ import annotations

import functools
import json
import math
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shared.schemas.query import MAX_CHAIN_LENGTH, ChainError, OpMethod, bind_chain, parse_chain

METHODS = [m.value for m in OpMethod]

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=300),
    st.binary(max_size=64),
)
any_json = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=6), st.dictionaries(st.text(max_size=12), inner, max_size=6)),
    max_leaves=40,
)
# values a real chain could carry, plus near misses (class names, colours, relations, ordinals)
words = st.sampled_from(
    ["car", "vehicle", "building", "red", "dark red", "north", "left", "first", "last", "2", "-1", "", " ", "nan"]
)
arg = st.one_of(scalars, words, st.lists(st.one_of(scalars, words), max_size=20), any_json)
step = st.fixed_dictionaries(
    {"method": st.one_of(st.sampled_from(METHODS), st.text(max_size=30), scalars)},
    optional={
        "args": st.one_of(st.lists(arg, max_size=10), arg),
        "kwargs": st.one_of(st.dictionaries(st.text(max_size=20), arg, max_size=10), arg),
        "extra": arg,
    },
)
chains = st.one_of(st.lists(step, max_size=MAX_CHAIN_LENGTH + 2), any_json)


def validate(raw: Any) -> None:
    """The property: a bound chain, or a ChainError pointing inside the chain."""
    try:
        bound = bind_chain(parse_chain(raw))
    except ChainError as exc:
        assert exc.step >= 0 and exc.reason
        assert not isinstance(raw, list) or exc.step < max(1, len(raw))
        return
    assert isinstance(raw, list) and 1 <= len(bound) == len(raw) <= MAX_CHAIN_LENGTH


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(chains)
def test_arbitrary_json_is_bound_or_a_chain_error(raw):
    validate(raw)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(step, min_size=1, max_size=MAX_CHAIN_LENGTH))
def test_chain_shaped_input_with_any_arguments(raw):
    validate(raw)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=2000))
def test_json_decoded_from_arbitrary_bytes(data):
    try:
        raw = json.loads(data)
    except ValueError:
        raw = data  # not JSON: the bytes themselves
    validate(raw)


@settings(max_examples=150, deadline=None)
@given(st.text(min_size=0, max_size=4000), st.sampled_from(METHODS))
def test_arbitrary_unicode_in_every_position(text, method):
    for raw in (
        text,
        [text],
        [{"method": text}],
        [{"method": method, "args": [text]}],
        [{"method": method, "kwargs": {text: text}}],
        [{"method": method, "args": [[text] * 3]}],
    ):
        validate(raw)


@pytest.mark.parametrize(
    "raw",
    [
        None,
        "",
        b"",
        [],
        {},
        [{}],
        [None],
        [[]],
        "[]",
        b"\x00\xff\xfe",
        [b"\x00"],
        [{"method": b"nearest_to"}],
        [{"method": "nearest_to", "args": [b"\x00\xff"]}],
        [{"method": "\x00"}],
        [{"method": "get_geonode_by_name", "args": ["\ud800"]}],  # a lone surrogate
        [{"method": "select_ordinal", "args": [math.nan]}],
        [{"method": "select_ordinal", "args": [math.inf]}],
        [{"method": "select_ordinal", "args": [10**400]}],
        [{"method": "filter_by_class", "args": ["car"], "kwargs": {"class_name": "car"}}],
        [{"method": "filter_by_class", "args": ["car", "x", "y", "z", "w", "v", "u", "t", "s"]}],
        [{"method": "nearest_to", "args": [], "kwargs": {"": None}}],
        [{"method": "get_geonode_by_name", "args": ["x" * 1_000_000]}],
        [{"method": "get_geonode_by_name", "args": ["One Stop"]}] * (MAX_CHAIN_LENGTH + 1),
        [{"method": "get_geonode_by_name", "args": ["One Stop"]}] * 100_000,
        ["x" * 10_000_000],
    ],
    ids=lambda v: repr(v)[:40],
)
def test_empty_huge_and_binary_inputs(raw):
    validate(raw)


def test_deeply_nested_arguments():
    deep: Any = "car"
    for _ in range(5000):
        deep = [deep]
    validate([{"method": "filter_by_class", "args": [deep]}])
    nested: Any = {}
    for _ in range(5000):
        nested = {"a": nested}
    validate([{"method": "filter_by_class", "kwargs": nested}])


def test_a_valid_chain_binds():
    validate(
        [
            {"method": "get_geonode_by_name", "args": ["One Stop"]},
            {"method": "get_child_nodes", "args": []},
            {"method": "filter_by_class", "args": ["car"]},
        ]
    )


@pytest.mark.parametrize("method", [["nearest_to"], {"x": 1}])
def test_an_unhashable_method_is_a_chain_error(method):
    with pytest.raises(ChainError):
        parse_chain([{"method": method}])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=500), st.sampled_from(["utf-8", "latin-1"]))
def test_the_parsers_chain_binds_for_binary_input(data, encoding):
    """The instruction parser on bytes decoded any way (lone surrogates included) still yields a chain
    that binds (its own property tests cover Unicode text, empty and huge input)."""
    text = data.decode(encoding, "surrogateescape")
    parsed = _parser().parse(text, ["One Stop", "Walsall Road", "McDonald's"]).parsed
    validate([op.json_dict() for op in parsed.op_chain])


@functools.cache
def _parser() -> Any:
    from services.reasoner.parsing import InstructionParser

    return InstructionParser()
