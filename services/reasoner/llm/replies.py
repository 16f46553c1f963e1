"""What the LLM must answer, as pydantic models, and their JSON schemas for structured output.

Replies are parsed strictly: the message content is one JSON object (optionally the whole content
is a single ```json fenced block) validated against these models — unknown keys, wrong types and
actions outside the 13-action space are errors. No substring matching, no "JSON repair".
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Collection
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shared.schemas.actions import Action
from shared.schemas.decision import MAX_ACTIONS_PER_DECISION
from shared.schemas.query import OpMethod
from shared.schemas.vocab import Color, ObjectClass, Relation

Scalar = Annotated[str, Field(max_length=200)] | int | float | bool | None


class Reply(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class DecisionReply(Reply):
    """Navigate / Search: chain-of-thought first, then the actions (paper appendix B)."""

    reasoning: Annotated[str, Field(max_length=2000)]
    actions: Annotated[list[Action], Field(max_length=MAX_ACTIONS_PER_DECISION)]
    waypoint: Annotated[list[float], Field(min_length=2, max_length=2)] | None
    stage_done: bool


class SubGoalReply(Reply):
    goal: Annotated[str, Field(min_length=1, max_length=500)]
    desired_state: Annotated[str, Field(max_length=500)]
    strategy: Literal["Navigate", "Search", "Localize", "Locate"]  # the reference prompts' "Locate" = Localize
    landmark: Annotated[str, Field(max_length=200)] | None


class PlanReply(Reply):
    reasoning: Annotated[str, Field(max_length=2000)]
    summary: Annotated[str, Field(max_length=1000)]
    sub_goals: Annotated[list[SubGoalReply], Field(min_length=1, max_length=8)]


class OperationReply(Reply):
    method: OpMethod
    args: Annotated[list[Scalar], Field(max_length=8)]


class ChainReply(Reply):
    reasoning: Annotated[str, Field(max_length=2000)]
    chain: Annotated[list[OperationReply], Field(min_length=1, max_length=16)]


class SurroundingReply(Reply):
    object_class: ObjectClass
    colors: Annotated[list[Color], Field(max_length=8)]
    relation: Relation | None


class ParseReply(Reply):
    reasoning: Annotated[str, Field(max_length=2000)]
    target_class: ObjectClass
    target_colors: Annotated[list[Color], Field(max_length=8)]
    landmarks: Annotated[list[Annotated[str, Field(max_length=200)]], Field(max_length=32)]
    primary_landmark: Annotated[str, Field(max_length=200)] | None
    surroundings: Annotated[list[SurroundingReply], Field(max_length=16)]
    relations: Annotated[list[Relation], Field(max_length=32)]


class ReplyInvalid(ValueError):
    """The content is not a valid reply; ``reason`` is one line for logs and ``Decision.fallback``."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


_FENCE = re.compile(r"```(?:json|JSON)?[ \t]*\n?(.*?)\n?[ \t]*```", re.DOTALL)


def parse_reply(content: str, model: type[Reply], max_chars: int) -> Reply:
    """Content → validated model, or :class:`ReplyInvalid` with the first problem."""
    if len(content) > max_chars:
        raise ReplyInvalid(f"reply is {len(content)} characters (limit {max_chars})")
    text = content.strip()
    if not text:
        raise ReplyInvalid("reply is empty")
    fenced = _FENCE.fullmatch(text)
    if fenced is not None:
        text = fenced.group(1).strip()
    try:
        return model.model_validate_json(text)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err.get("loc", ())) or "reply"
        kind = "not valid JSON" if err.get("type") == "json_invalid" else str(err.get("msg", "invalid"))
        raise ReplyInvalid(f"{where}: {kind}"[:300]) from None


def rewrite_schema(
    model: type[BaseModel], dropped: Collection[str], node: Callable[[dict[str, Any]], dict[str, Any]]
) -> dict[str, Any]:
    """The model's JSON schema with refs inlined, the ``dropped`` keys removed everywhere, every object
    closed (all properties required, no additional ones), and ``node`` applied to each node bottom-up:
    the one walk behind the strict (OpenAI) and the decoding (hf grammar) schemas."""
    raw = model.model_json_schema()
    defs = raw.pop("$defs", {})

    def fix(n: Any) -> Any:
        if isinstance(n, list):
            return [fix(x) for x in n]
        if not isinstance(n, dict):
            return n
        if "$ref" in n:
            return fix(copy.deepcopy(defs[n["$ref"].split("/")[-1]]))
        out = {k: fix(v) for k, v in n.items() if k not in dropped}
        if out.get("type") == "object" and "properties" in out:
            out["required"] = list(out["properties"])
            out["additionalProperties"] = False
        return node(out)

    result = fix(raw)
    assert isinstance(result, dict)
    return result


def strict_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The model's JSON schema in the subset OpenAI strict structured outputs accept.

    Refs inlined, every property required (optional ones are nullable), no additional properties,
    no defaults/titles/length bounds (pydantic still enforces the bounds on the reply).
    """
    dropped = ("title", "default", "maxLength", "minLength", "maxItems", "minItems", "description")
    return rewrite_schema(model, dropped, lambda n: n)
