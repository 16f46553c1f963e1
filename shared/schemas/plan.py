"""Plans: the stage scheduler's ordered sub-goals (paper §4.1, appendix A)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, field_validator

from shared.schemas.base import EpisodeId, Message
from shared.schemas.instruction import InstructionText, ParsedInstruction
from shared.schemas.priors import Landmark
from shared.schemas.vocab import Strategy

Text = Annotated[str, Field(max_length=1000)]


class SubGoal(Message):
    schema_name = "sub_goal"

    goal: Annotated[str, Field(min_length=1, max_length=1000)]
    desired_state: Text = ""
    strategy: Strategy
    landmark: Annotated[str, Field(max_length=200)] | None = None  # the landmark this sub-goal is about

    @field_validator("strategy", mode="before")
    @classmethod
    def _strategy(cls, v: object) -> object:
        # The reference code and its prompts say "Locate"; anything else unknown is rejected.
        if isinstance(v, str) and v.strip().lower() in {"locate", "localise", "localize"}:
            return Strategy.LOCALIZE
        if isinstance(v, str):
            for s in Strategy:
                if v.strip().lower() == s.value.lower():
                    return s
        return v


class Plan(Message):
    schema_name = "plan"

    summary: Text = ""
    sub_goals: Annotated[list[SubGoal], Field(min_length=1, max_length=8)]
    backend: Annotated[str, Field(max_length=32)] = "offline"
    fallback: Annotated[str, Field(max_length=500)] | None = None


class PlanRequest(Message):
    """``POST /v1/plan`` on the reasoner: the instruction and the landmarks it may mention."""

    schema_name = "plan_request"

    instruction: InstructionText
    landmarks: Annotated[list[Landmark], Field(max_length=5000)] = Field(default_factory=list)
    parsed: ParsedInstruction | None = None
    backend: Annotated[str, Field(max_length=32)] | None = None
    episode_id: EpisodeId | None = None  # counts the LLM usage to this episode
