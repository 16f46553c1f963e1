"""What a parse returns: :class:`ParseDetail`, the parse plus what the planner and the stage policies need."""

from __future__ import annotations

from dataclasses import dataclass

from services.reasoner.opchain import ChainSpec, Ordinal
from services.reasoner.parsing.coverage import UnusedRelation
from services.reasoner.parsing.phrases import Rewrite
from shared.schemas.instruction import ParsedInstruction
from shared.schemas.query import Operation
from shared.schemas.vocab import Color, Relation


@dataclass(frozen=True, slots=True)
class ParseDetail:
    """The parse plus what the planner and the stage policies need beyond the six fields."""

    parsed: ParsedInstruction
    target_found: bool
    roof_colors: tuple[Color, ...]
    primary_side: str | None  # compass side of the target relative to the primary landmark
    primary_relation: Relation | None
    anchors: tuple[str, ...]  # the other landmarks mentioned (they pick the stretch of a road)
    ordinal: Ordinal | None
    normalized: str
    spec: ChainSpec | None = None  # everything the chain was built from (landmark roles, counts, …)
    #: Relations the parse found that the chain does not carry, each with the reason.
    unused: tuple[UnusedRelation, ...] = ()
    #: Phrases read by meaning ("on the other side of the street from" → "across from").
    rewrites: tuple[Rewrite, ...] = ()
    #: Relation-like phrases before a landmark that no relation was sure enough for ("unknown relation").
    unknown_phrases: tuple[str, ...] = ()

    @property
    def op_chain(self) -> list[Operation]:
        return list(self.parsed.op_chain)
