"""What an op chain expresses, read back as (relation kind, anchor) facts.

The one place that maps chain operations to relation kinds (:data:`OP_KINDS`); the scorer of
:mod:`services.bench.language` and anything else that asks "did the chain say this?" read it here,
so a new operation is taught to every reader at once.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from services.bench.language_labels import RelationKind, RelationLabel
from shared.schemas.query import Operation, OpMethod
from shared.schemas.vocab import DIRECTION_RELATIONS, VEHICLE_CLASSES, EdgeRelation, ObjectClass

K = RelationKind
_DIRECTIONS = frozenset(r.value for r in DIRECTION_RELATIONS)
_VEHICLE_NAMES = frozenset({"vehicle", "van", "truck", *(c.value for c in VEHICLE_CLASSES)})

#: The mapping kind ↔ chain operations, the only place it is defined. Keys are what an operation
#: is; values the relation kinds it expresses. ``filter_by_relation(relation=R, landmark=A)``
#: expresses ``OP_KINDS["landmark:R"]`` about A; without a landmark, ``OP_KINDS["object:R"]`` (or
#: ``"object:R:vehicle"`` / ``"object:R:building"`` by the neighbour's class) about no anchor.
#: ``get_child_nodes`` from the landmark A the chain just fetched expresses ``"children:…"`` about A
#: by its relation types; after ``filter_by_class('parking_lot')`` its ``contains`` step is "the
#: cars in A's lot" (``"lot_children"``). ``select_ordinal`` expresses ordinal (and end_of when it
#: picks the first or last) about its ``from_landmark``, its ``along``, its ``viewer`` and the chain's
#: anchor; ``nearest_to(A, other=B)`` a corner of A and B. A compass side of a *road*
#: (``filter_by_relation(relation='south_of', landmark=<road>)``, or one side of its children) is
#: ``side_of_road``: memory reads the side of a line-like landmark from its nearest outline point, i.e.
#: which side of the carriageway; so is a count kept on the traveller's hand along a road
#: (``select_ordinal(travel_side=…, along=<road>)``); a count from ``map_edge`` is at the map's
#: edge (``edge_of_map``); a count from ``end`` / ``corner`` of the road ``along`` is at that
#: road's end (``end_of``) / corner (``corner``).
OP_KINDS: dict[str, frozenset[RelationKind]] = {
    "landmark:inside": frozenset({K.ON_ROAD, K.IN_LOT}),
    "landmark:fronts": frozenset({K.ON_ROAD, K.FACING}),
    "landmark:in_front_of": frozenset({K.IN_FRONT_OF}),
    "landmark:behind": frozenset({K.BEHIND}),
    "landmark:across_from": frozenset({K.ACROSS_FROM}),
    "landmark:between": frozenset({K.BETWEEN}),  # about landmark and other_landmark
    "landmark:at_end_of": frozenset({K.END_OF}),
    "landmark:adjacent_to": frozenset({K.NEXT_TO, K.NEAR}),
    "landmark:near": frozenset({K.NEAR}),
    "landmark:direction": frozenset({K.SIDE_OF}),
    "object:between": frozenset({K.BETWEEN}),
    "object:with": frozenset({K.WITH_VEHICLE}),
    "object:inside": frozenset({K.IN_LOT}),
    "object:in_front_of": frozenset({K.IN_FRONT_OF}),  # between a house and the road it faces
    "object:across_from": frozenset({K.ACROSS_FROM}),
    "object:direction": frozenset({K.SIDE_OF}),
    "object:adjacent_to:building": frozenset({K.IN_DRIVEWAY, K.NEXT_TO}),
    "object:adjacent_to:vehicle": frozenset({K.NEAR_VEHICLE, K.NEXT_TO}),
    "object:near:building": frozenset({K.NEAR}),
    "object:near:vehicle": frozenset({K.NEAR_VEHICLE, K.NEAR}),
    "object:same_row": frozenset({K.NEAR_VEHICLE}),
    "children:across_from": frozenset({K.ACROSS_FROM}),  # relation types include across_from
    "children:on": frozenset({K.ON_ROAD, K.NEXT_TO, K.NEAR}),  # only contains / adjacent_to
    "children:corner": frozenset({K.CORNER, K.NEAR}),  # near_corner first
    "children:direction": frozenset({K.SIDE_OF, K.NEAR}),  # one compass side (± adjacent_to)
    "children:near": frozenset({K.NEAR}),  # anything else around the landmark
    "lot_children": frozenset({K.IN_LOT}),
    "select_ordinal": frozenset({K.ORDINAL}),
    "select_ordinal:end": frozenset({K.ORDINAL, K.END_OF}),
    "nearest_to:other": frozenset({K.CORNER}),
}


@dataclass(frozen=True, slots=True)
class Expressed:
    """A relation kind a chain expresses, and the landmark it ties it to (None: no landmark)."""

    kind: RelationKind
    anchor: str | None


def _kw(op: Operation, key: str) -> Any:
    return op.kwargs.get(key)


def _arg(op: Operation) -> str | None:
    return str(op.args[0]) if op.args else None


def _children_key(rels: Sequence[str]) -> str:
    found = set(rels)
    if EdgeRelation.ACROSS_FROM.value in found:
        return "children:across_from"
    if found <= {EdgeRelation.CONTAINS.value, EdgeRelation.ADJACENT_TO.value}:
        return "children:on"
    if rels and rels[0] == EdgeRelation.NEAR_CORNER.value:
        return "children:corner"
    dirs = found & _DIRECTIONS
    if dirs and len(dirs) <= 3 and found - dirs <= {EdgeRelation.ADJACENT_TO.value}:
        return "children:direction"
    return "children:near"


def _filter_key(op: Operation) -> str:
    rel = str(_kw(op, "relation"))
    rel_key = "direction" if rel in _DIRECTIONS else rel
    if _kw(op, "landmark"):
        return f"landmark:{rel_key}"
    if rel in ("adjacent_to", "near"):
        cls = str(_kw(op, "object_class") or "")
        return f"object:{rel}:{'vehicle' if cls in _VEHICLE_NAMES else 'building'}"
    return f"object:{rel_key}"


def _ordinal_facts(op: Operation, primary: str | None, lines: Iterable[str] = ()) -> set[Expressed]:
    """A count is about its origin, its line, its viewer, the chain's anchor and ``lines``: the
    landmarks the candidates were kept for fronting or standing in (the count runs along them)."""
    pos = _kw(op, "position") if "position" in op.kwargs else (op.args[0] if op.args else None)
    kinds = OP_KINDS["select_ordinal:end" if pos in (1, "first", "last") else "select_ordinal"]
    anchors = {_kw(op, "from_landmark"), _kw(op, "along"), _kw(op, "viewer"), primary, None, *lines}
    out = {Expressed(k, a if a is None else str(a)) for k in kinds for a in anchors}
    if _kw(op, "travel_side") and _kw(op, "along"):
        out.add(Expressed(K.SIDE_OF_ROAD, str(_kw(op, "along"))))
    side = _kw(op, "from_side") if "from_side" in op.kwargs else (op.args[1] if len(op.args) > 1 else None)
    if side == "map_edge":
        out.add(Expressed(K.EDGE_OF_MAP, None))  # counted in from the map's edge: at it
    if side in ("end", "corner") and _kw(op, "along"):  # counted along a road from its end / corner
        out.add(Expressed(K.END_OF if side == "end" else K.CORNER, str(_kw(op, "along"))))
    return out


#: Operation keys that, about a road, say which side of it the target is on.
_ROAD_SIDE_KEYS = frozenset({"landmark:direction", "children:direction"})


def expressed(chain: Sequence[Operation], roads: Iterable[str] = ()) -> set[Expressed]:
    """Every (relation kind, anchor) the chain expresses, by :data:`OP_KINDS` (``roads``: the
    landmark names that are roads, for ``side_of_road``)."""
    road_names = {r.casefold() for r in roads}
    lines: list[str] = []  # landmarks the candidates front or stand in, so far
    out: set[Expressed] = set()
    primary: str | None = None
    current: str | None = None  # the landmark the next get_child_nodes starts from
    lot = False
    for op in chain:
        m = op.method
        if m is OpMethod.GET_GEONODE_BY_NAME:
            current = _arg(op)
            primary = primary or current
            continue
        key: str | None = None
        anchor: str | None = None
        if m is OpMethod.GET_CHILD_NODES and current is not None:
            rels = [str(r) for r in (_kw(op, "relation_type") or ["contains"])]
            key = "lot_children" if lot and EdgeRelation.CONTAINS.value in rels else _children_key(rels)
            anchor = current
        elif m is OpMethod.FILTER_BY_CLASS:
            lot = _arg(op) == ObjectClass.PARKING_LOT.value
        elif m is OpMethod.FILTER_BY_RELATION:
            key = _filter_key(op)
            anchor = _kw(op, "landmark")
            if anchor and _kw(op, "relation") in ("fronts", "inside"):
                lines.append(str(anchor))
            if _kw(op, "other_landmark"):
                out.add(Expressed(K.BETWEEN, str(_kw(op, "other_landmark"))))
        elif m is OpMethod.SELECT_ORDINAL:
            out |= _ordinal_facts(op, primary, lines)
        elif m is OpMethod.NEAREST_TO and _kw(op, "other"):
            out |= {Expressed(K.CORNER, _arg(op)), Expressed(K.CORNER, str(_kw(op, "other")))}
        if key is not None:
            out |= {Expressed(k, anchor) for k in OP_KINDS.get(key, frozenset())}
            if key in _ROAD_SIDE_KEYS and anchor is not None and str(anchor).casefold() in road_names:
                out.add(Expressed(K.SIDE_OF_ROAD, anchor))
    return out


def _same(a: str | None, b: str | None) -> bool:
    return (a or "").casefold() == (b or "").casefold()


def carried(rel: RelationLabel, facts: Iterable[Expressed]) -> bool:
    """The chain expresses the relation's kind, tied to its landmark when it names one.

    A relation to an unnamed object (no anchor, a ``ref``) needs an operation about objects (one
    with no landmark): "near the track" is not carried by the children of some landmark.
    """
    want = rel.wanted_anchor()
    if want is None and rel.ref is not None:
        return any(f.kind is rel.kind and f.anchor is None for f in facts)
    return any(f.kind is rel.kind and (want is None or _same(f.anchor, want)) for f in facts)


def present(rel: RelationLabel, facts: Iterable[Expressed]) -> bool:
    """The chain expresses the relation's kind (any anchor)."""
    return any(f.kind is rel.kind for f in facts)
