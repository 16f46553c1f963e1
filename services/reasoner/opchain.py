"""Operation chains for the memory service, built from a parse (the offline Localize query).

The chain reads like the paper's appendix: the anchoring landmark, the objects related to it, the
target's class and colour, then what disambiguates (a neighbour relation, an ordinal, or the
nearest to the landmark). Every chain is validated with :func:`parse_chain` + :func:`bind_chain`
before it leaves the reasoner, so the memory service never sees a chain that does not bind.

Relation tags map to scene-graph edge relations with generous alternatives (the memory service
relaxes further when a step empties the candidate set).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from shared.schemas.query import Operation, OpMethod, bind_chain, parse_chain
from shared.schemas.vocab import Color, EdgeRelation, ObjectClass, Relation

_NEAR = (EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO, EdgeRelation.NEAR_CORNER)

#: Relation of the target to its anchoring landmark → edge relations to follow from the landmark.
CHILD_RELATIONS: dict[Relation | None, tuple[EdgeRelation, ...]] = {
    None: _NEAR,
    Relation.INSIDE: (EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO),
    Relation.ON_ROAD: (EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO),
    Relation.NEXT_TO: _NEAR,
    Relation.NEAR: _NEAR,
    Relation.IN_FRONT_OF: _NEAR,
    Relation.BEHIND: _NEAR,
    Relation.BETWEEN: _NEAR,
    Relation.LEFT_OF: _NEAR,
    Relation.RIGHT_OF: _NEAR,
    Relation.ORDINAL: _NEAR,
    Relation.ROW: _NEAR,
    Relation.EDGE_OF_MAP: _NEAR,
    Relation.CORNER: (EdgeRelation.NEAR_CORNER, EdgeRelation.ADJACENT_TO, EdgeRelation.CONTAINS),
    Relation.ACROSS_FROM: (EdgeRelation.ACROSS_FROM, EdgeRelation.ADJACENT_TO, EdgeRelation.NEAR_CORNER),
    Relation.NORTH_OF: (
        EdgeRelation.NORTH_OF,
        EdgeRelation.NORTHEAST_OF,
        EdgeRelation.NORTHWEST_OF,
        EdgeRelation.ADJACENT_TO,
    ),
    Relation.SOUTH_OF: (
        EdgeRelation.SOUTH_OF,
        EdgeRelation.SOUTHEAST_OF,
        EdgeRelation.SOUTHWEST_OF,
        EdgeRelation.ADJACENT_TO,
    ),
    Relation.EAST_OF: (
        EdgeRelation.EAST_OF,
        EdgeRelation.NORTHEAST_OF,
        EdgeRelation.SOUTHEAST_OF,
        EdgeRelation.ADJACENT_TO,
    ),
    Relation.WEST_OF: (
        EdgeRelation.WEST_OF,
        EdgeRelation.NORTHWEST_OF,
        EdgeRelation.SOUTHWEST_OF,
        EdgeRelation.ADJACENT_TO,
    ),
}

#: Side words of the parse → the relation of the target to the landmark.
SIDE_RELATIONS: dict[str, Relation] = {
    "north": Relation.NORTH_OF,
    "south": Relation.SOUTH_OF,
    "east": Relation.EAST_OF,
    "west": Relation.WEST_OF,
}

#: A surrounding's relation tag → the neighbour relation of ``filter_by_relation``.
NEIGHBOUR_RELATIONS: dict[Relation, str] = {
    Relation.NEXT_TO: "adjacent_to",
    Relation.NEAR: "near",
    Relation.IN_FRONT_OF: "near",
    Relation.BEHIND: "near",
    Relation.ACROSS_FROM: "across_from",
    Relation.ROW: "same_row",
    Relation.NORTH_OF: "north_of",
    Relation.SOUTH_OF: "south_of",
    Relation.EAST_OF: "east_of",
    Relation.WEST_OF: "west_of",
}
_NEIGHBOUR_CLASSES = frozenset({ObjectClass.CAR, ObjectClass.VAN_TRUCK, ObjectClass.BUILDING})


@dataclass(frozen=True, slots=True)
class Ordinal:
    position: int | str  # 1-based, or "first" / "middle" / "last"
    from_side: str = "left"
    unit: str = "object"


@dataclass(frozen=True, slots=True)
class ChainSpec:
    """What a chain is built from (the parse, flattened)."""

    target_class: ObjectClass
    generic_vehicle: bool = False  # "the white vehicle": car or van (the query's "vehicle" class)
    target_colors: tuple[Color, ...] = ()
    roof_colors: tuple[Color, ...] = ()
    primary: str | None = None
    primary_relation: Relation | None = None
    primary_side: str | None = None
    neighbours: tuple[tuple[Relation, ObjectClass, Color | None], ...] = ()
    ordinal: Ordinal | None = None


def _op(method: OpMethod, *args: Any, **kwargs: Any) -> Operation:
    return Operation(method=method, args=list(args), kwargs=kwargs)


def target_color(spec: ChainSpec) -> Color | None:
    """The colour to filter on: from the air a building's colour is its roof's."""
    if spec.target_class is ObjectClass.BUILDING and spec.roof_colors:
        return spec.roof_colors[0]
    return spec.target_colors[0] if spec.target_colors else None


def build_chain(spec: ChainSpec) -> list[Operation]:
    ops: list[Operation] = []
    if spec.primary:
        ops.append(_op(OpMethod.GET_GEONODE_BY_NAME, spec.primary[:200]))
        rel = spec.primary_relation
        if spec.primary_side in SIDE_RELATIONS:
            rel = SIDE_RELATIONS[spec.primary_side]
        rels = CHILD_RELATIONS.get(rel, _NEAR)
        ops.append(_op(OpMethod.GET_CHILD_NODES, relation_type=[r.value for r in rels]))
    ops.append(_op(OpMethod.FILTER_BY_CLASS, "vehicle" if spec.generic_vehicle else spec.target_class.value))
    colour = target_color(spec)
    if colour is not None:
        ops.append(_op(OpMethod.FILTER_BY_ATTRIBUTE, "color", colour.value))
    ops.extend(_neighbour_ops(spec.neighbours))
    if spec.ordinal is not None:
        o = spec.ordinal
        ops.append(_op(OpMethod.SELECT_ORDINAL, o.position, o.from_side, o.unit))
    else:
        ops.append(_op(OpMethod.NEAREST_TO, spec.primary[:200] if spec.primary else "uav"))
    return validate(ops)


def _neighbour_ops(neighbours: Sequence[tuple[Relation, ObjectClass, Color | None]]) -> list[Operation]:
    between = [(c, col) for rel, c, col in neighbours if rel is Relation.BETWEEN and c in _NEIGHBOUR_CLASSES]
    if len(between) >= 1:
        (c1, col1), (c2, col2) = between[0], between[1] if len(between) > 1 else between[0]
        kw: dict[str, Any] = {"relation": "between", "object_class": c1.value, "other_class": c2.value}
        if col1 is not None:
            kw["color"] = col1.value
        if col2 is not None:
            kw["other_color"] = col2.value
        return [_op(OpMethod.FILTER_BY_RELATION, **kw)]
    for rel, cls, col in neighbours:
        if rel in NEIGHBOUR_RELATIONS and cls in _NEIGHBOUR_CLASSES:
            kw = {"relation": NEIGHBOUR_RELATIONS[rel], "object_class": cls.value}
            if col is not None:
                kw["color"] = col.value
            return [_op(OpMethod.FILTER_BY_RELATION, **kw)]
    return []


def validate(ops: Sequence[Operation]) -> list[Operation]:
    """Round-trip through the memory service's own checks (raises ChainError naming the step)."""
    chain = parse_chain([op.model_dump(mode="json") for op in ops])
    bind_chain(chain)
    return chain
