"""The op-chain language's binding: aliases, colour words, and errors that name the step."""

from __future__ import annotations

import pytest

from shared.schemas import Color, EdgeRelation
from shared.schemas.query import ChainError, bind_chain, normalize_color, parse_chain


def test_relation_aliases_and_comma_lists():
    (op,) = bind_chain(parse_chain([{"method": "get_child_nodes", "kwargs": {"relation_type": "next to, in, north"}}]))
    assert op.params.relation_type == (EdgeRelation.ADJACENT_TO, EdgeRelation.CONTAINS, EdgeRelation.NORTH_OF)


@pytest.mark.parametrize(
    ("word", "colour"), [("Grey", Color.GRAY), ("dark red", Color.DARK_RED), ("navy", Color.DARK_BLUE)]
)
def test_colour_words_are_normalised(word, colour):
    assert normalize_color(word) is colour
    (op,) = bind_chain(parse_chain([{"method": "filter_by_attribute", "args": ["color", word]}]))
    assert op.params.value == colour.value
    (rel,) = bind_chain(parse_chain([{"method": "filter_by_relation", "kwargs": {"relation": "near", "color": word}}]))
    assert rel.params.color is colour


@pytest.mark.parametrize(
    ("chain", "step", "text"),
    [
        ([{"method": "get_geonode_by_name", "args": ["A"]}, {"method": "eval", "args": []}], 1, "unknown method"),
        ([{"method": "filter_by_attribute", "args": ["color", "plaid"]}], 0, "unknown colour"),
        ([{"method": "get_child_nodes", "kwargs": {"relation_type": "under"}}], 0, "unknown relation"),
        ([{"method": "select_ordinal", "kwargs": {"position": 99}}], 0, "between 1 and 50"),
        ([{"method": "nearest_to", "kwargs": {"nme": "x"}}], 0, "has no argument 'nme'"),
    ],
)
def test_errors_name_the_step(chain, step, text):
    with pytest.raises(ChainError) as exc:
        bind_chain(parse_chain(chain))
    assert exc.value.step == step and text in str(exc.value)
