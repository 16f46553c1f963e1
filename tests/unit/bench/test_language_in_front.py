"""The scorer's reading of "in front of" an unnamed object: ``filter_by_relation(in_front_of, object_class=…)``."""

from __future__ import annotations

from typing import Any

from services.bench.language import carried, expressed
from services.bench.language_chain import Expressed
from services.bench.language_labels import RelationKind, RelationLabel
from shared.schemas.query import Operation, OpMethod

K = RelationKind


def op(method: str, *args: Any, **kwargs: Any) -> Operation:
    return Operation(method=OpMethod(method), args=list(args), kwargs=kwargs)


def rel(kind: K, **kw: Any) -> RelationLabel:
    return RelationLabel.model_validate({"kind": kind, **kw})


def test_in_front_of_an_object_carries_the_relation_to_that_unnamed_object():
    chain = [
        op("get_geonode_by_name", "Fenwick Row"),
        op("get_child_nodes", relation_type=["contains", "adjacent_to"]),
        op("filter_by_class", "car"),
        op("filter_by_relation", relation="in_front_of", object_class="building", color="blue"),
        op("nearest_to", "Fenwick Row"),
    ]
    facts = expressed(chain)
    assert Expressed(K.IN_FRONT_OF, None) in facts
    assert carried(rel(K.IN_FRONT_OF, ref="cottage"), facts)
    assert not carried(rel(K.IN_FRONT_OF, anchor="Fenwick Row"), facts)  # not in front of the named road


def test_in_front_of_a_landmark_is_still_about_the_landmark_not_an_object():
    facts = expressed([op("filter_by_relation", relation="in_front_of", landmark="Moorgate Hall")])
    assert carried(rel(K.IN_FRONT_OF, anchor="Moorgate Hall"), facts)
    assert not carried(rel(K.IN_FRONT_OF, ref="cottage"), facts)
