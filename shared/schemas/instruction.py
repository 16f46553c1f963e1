"""Instructions and their parse (reasoner issue §1)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from shared.schemas.base import EpisodeId, Message
from shared.schemas.query import OpChain
from shared.schemas.vocab import Color, ObjectClass, Relation

MAX_INSTRUCTION_CHARS = 2000
InstructionText = Annotated[str, Field(min_length=1, max_length=MAX_INSTRUCTION_CHARS)]
LandmarkNames = Annotated[list[Annotated[str, Field(min_length=1, max_length=200)]], Field(max_length=5000)]


class TargetSpec(Message):
    """The object to find (not its surroundings)."""

    schema_name = "target"

    object_class: ObjectClass = Field(alias="class")
    colors: Annotated[list[Color], Field(max_length=8)] = Field(default_factory=list)
    attributes: Annotated[
        dict[Annotated[str, Field(max_length=64)], Annotated[str, Field(max_length=200)]],
        Field(max_length=16),
    ] = Field(default_factory=dict)


class Surrounding(Message):
    """Another object the text uses to pin the target."""

    schema_name = "surrounding"

    object_class: ObjectClass = Field(alias="class")
    colors: Annotated[list[Color], Field(max_length=8)] = Field(default_factory=list)
    relation: Relation | None = None


class UnusedRelation(Message):
    """A relation the parse found that the op chain cannot express, and why (never dropped silently)."""

    schema_name = "unused_relation"

    kind: Relation
    phrase: Annotated[str, Field(max_length=200)] | None = None  # the words that said it, as normalised
    anchor: Annotated[str, Field(max_length=200)] | None = None  # the landmark it was said of, when one was
    reason: Annotated[str, Field(min_length=1, max_length=200)]


class ParsedInstruction(Message):
    """The six fields of the reasoner issue §1, plus the relations the chain cannot carry ("Understanding
    that generalises", item 2: reported in the parse result, never silently dropped)."""

    schema_name = "parsed_instruction"

    target: TargetSpec
    landmarks: LandmarkNames = Field(default_factory=list)
    primary_landmark: Annotated[str, Field(max_length=200)] | None = None
    surroundings: Annotated[list[Surrounding], Field(max_length=16)] = Field(default_factory=list)
    relations: Annotated[list[Relation], Field(max_length=32)] = Field(default_factory=list)
    op_chain: OpChain
    unused: Annotated[list[UnusedRelation], Field(max_length=32)] = Field(default_factory=list)


class ParseRequest(Message):
    """``POST /v1/parse`` on the reasoner."""

    schema_name = "parse_request"

    instruction: InstructionText
    landmarks: LandmarkNames = Field(default_factory=list)
    backend: Annotated[str, Field(max_length=32)] | None = None
    episode_id: EpisodeId | None = None  # counts the LLM usage to this episode
