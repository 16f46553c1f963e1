"""Which relations of a parse reach its chain, and why the others do not.

Every relation tag the parser finds must either be carried by an operation of the chain or be
reported with a reason (:class:`UnusedRelation`); nothing is dropped silently. A tag is *carried*
when the chain has an operation that tests it (``across_from`` by a filter or the children across
the road, an ordinal by ``select_ordinal``, a side by a directional filter or a count from that side).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from shared.schemas.instruction import UnusedRelation as UnusedReport
from shared.schemas.query import Operation, OpMethod
from shared.schemas.vocab import Relation


@dataclass(frozen=True, slots=True)
class UnusedRelation:
    """A relation the parse found that the chain does not carry."""

    relation: Relation
    reason: str
    phrase: str | None = None  # the words that said it
    anchor: str | None = None  # the landmark it was said of

    def report(self) -> UnusedReport:
        """As the parse result carries it (:attr:`ParsedInstruction.unused`)."""
        return UnusedReport(
            kind=self.relation,
            phrase=self.phrase[:200] if self.phrase else None,
            anchor=self.anchor[:200] if self.anchor else None,
            reason=self.reason[:200] or "not carried by the chain",
        )


def _values(op: Operation) -> set[str]:
    out: set[str] = set()
    for v in [*op.args, *op.kwargs.values()]:
        if isinstance(v, list):
            out.update(str(x) for x in v)
        elif v is not None:
            out.add(str(v))
    return out


def _relations(ops: Sequence[Operation]) -> set[str]:
    """Every relation word the chain tests (filters, children, ordinal sides, corners)."""
    out: set[str] = set()
    for op in ops:
        if op.method in (OpMethod.FILTER_BY_RELATION, OpMethod.GET_CHILD_NODES):
            out |= _values(op)
        if op.method is OpMethod.SELECT_ORDINAL:
            out |= {"ordinal", *_values(op)}
            if op.kwargs.get("unit") == "row" or "row" in op.args:
                out.add("row")
        if op.method is OpMethod.NEAREST_TO and "other" in op.kwargs:
            out.add("near_corner")
    return out


_DIRECTIONS: dict[Relation, tuple[str, ...]] = {
    Relation.NORTH_OF: ("north_of", "northeast_of", "northwest_of", "north", "top"),
    Relation.SOUTH_OF: ("south_of", "southeast_of", "southwest_of", "south", "bottom"),
    Relation.EAST_OF: ("east_of", "northeast_of", "southeast_of", "east", "right"),
    Relation.WEST_OF: ("west_of", "northwest_of", "southwest_of", "west", "left"),
    Relation.LEFT_OF: ("west_of", "left", "west"),
    Relation.RIGHT_OF: ("east_of", "right", "east"),
}
_CARRIED_BY: dict[Relation, tuple[str, ...]] = {
    Relation.ACROSS_FROM: ("across_from",),
    Relation.BETWEEN: ("between",),
    Relation.BEHIND: ("behind",),
    Relation.IN_FRONT_OF: ("in_front_of", "fronts", "with"),
    Relation.NEXT_TO: ("adjacent_to", "with", "same_row"),
    Relation.ORDINAL: ("ordinal",),
    Relation.EDGE_OF_MAP: ("map_edge",),  # a count in from the map's edge
    Relation.ROW: ("row", "same_row"),
    Relation.CORNER: ("near_corner", "corner"),  # a count from the road's corner (select_ordinal from_side)
    Relation.INSIDE: ("inside", "contains", "fronts", "with"),
    Relation.ON_ROAD: ("contains", "inside", "fronts", "adjacent_to"),
    Relation.NEAR: ("near", "adjacent_to", "contains", "near_corner"),
    **_DIRECTIONS,
}
_WHY: dict[Relation, str] = {
    Relation.EDGE_OF_MAP: "the chain has no operation for the edge of the map (only a count from it)",
    Relation.BETWEEN: "between needs two neighbours of a class the chain can test (car, van, building)",
    Relation.ORDINAL: "no line, side or landmark to count from",
    Relation.ROW: "no row of a parking lot to count",
    Relation.ACROSS_FROM: "across from nothing the chain can name (no landmark or neighbour after it)",
    Relation.BEHIND: "behind nothing the chain can name (a landmark is needed)",
    Relation.IN_FRONT_OF: "in front of nothing the chain can name (a landmark or the target's house)",
    Relation.CORNER: "a corner without two named roads",
}


def unused_relations(
    tags: Sequence[Relation],
    chain: Sequence[Operation],
    reasons: Sequence[str] = (),
    anchored: bool = False,
    also: frozenset[str] = frozenset(),
    phrases: Mapping[Relation, str] | None = None,
    anchors: Mapping[Relation, str] | None = None,
) -> list[UnusedRelation]:
    """The tags the chain does not carry; ``reasons`` (from the count frames) explain ordinals first;
    ``also``: relations the chain carries in a form :func:`_relations` cannot see (a between pair);
    ``phrases`` / ``anchors``: the words that said each tag and the landmark it was said of."""
    tested = _relations(chain) | also
    out: list[UnusedRelation] = []
    for tag in dict.fromkeys(tags):
        carried = _CARRIED_BY.get(tag, ())
        if any(c in tested for c in carried):
            continue
        if tag in (Relation.NEAR, Relation.ON_ROAD, Relation.INSIDE) and anchored:
            continue  # the anchor's children already are what is near it / on it / in it
        if tag is Relation.CORNER and "from_landmark" in {k for op in chain for k in op.kwargs}:
            continue
        why = _WHY.get(tag, "no landmark or neighbour the chain can test it against")
        if tag is Relation.ORDINAL and reasons:
            why = "; ".join(reasons)
        phrase = (phrases or {}).get(tag)
        out.append(UnusedRelation(tag, why[:200], phrase, (anchors or {}).get(tag)))
    return out
