"""The op-chain schema's counts along a road from its end or corner: what binds and what is refused."""

from __future__ import annotations

import pytest

from shared.schemas.query import ChainError, Operation, OpMethod, SelectOrdinal, bind_operation


def _bind(**kwargs: object) -> SelectOrdinal:
    op = Operation(method=OpMethod.SELECT_ORDINAL, kwargs=kwargs)  # type: ignore[arg-type]
    params = bind_operation(op).params
    assert isinstance(params, SelectOrdinal)
    return params


@pytest.mark.parametrize("side", ["end", "corner"])
def test_a_count_from_a_place_on_a_road_binds_with_the_road(side):
    p = _bind(position=2, from_side=side, along="Elm Way")
    assert (p.from_side, p.along, p.from_landmark) == (side, "Elm Way", None)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"position": 1, "from_side": "end"},  # which road?
        {"position": 1, "from_side": "corner", "along": "Elm Way", "from_landmark": "Oak Road"},
        {"position": 1, "from_side": "end", "along": "Elm Way", "unit": "row"},
        {"position": 1, "from_side": "end", "along": "Elm Way", "travel_side": "left"},
        {"position": 1, "from_side": "north", "along": "Elm Way"},  # along only splits a count on a road
    ],
)
def test_a_count_from_a_road_place_without_its_road_or_with_another_origin_is_refused(kwargs):
    with pytest.raises(ChainError):
        _bind(**kwargs)
