"""Reasoner decisions: stage policy input (the rationale and memory view) and output (actions)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from shared.schemas.actions import Action
from shared.schemas.base import EpisodeId, Finite, Message, Point, Pose
from shared.schemas.instruction import InstructionText, ParsedInstruction
from shared.schemas.plan import SubGoal
from shared.schemas.priors import BoundsModel, Landmark
from shared.schemas.query import OpChain
from shared.schemas.vocab import Color, ObjectClass, Strategy

MAX_ACTIONS_PER_DECISION = 10
MAX_TRAIL = 1001  # one pose per step of the longest episode (``EpisodeRequest.max_steps``), start included
B64 = Annotated[str, Field(max_length=8_000_000)]


class Rationale(Message):
    """The paper's Φ: distance/bearing to the landmark (Navigate), view field and coverage (Search)."""

    schema_name = "rationale"

    landmark: Annotated[str, Field(max_length=200)] | None = None
    distance_m: Annotated[float, Field(ge=0.0)] | None = None  # to the landmark region
    bearing_deg: Finite | None = None  # clockwise from north
    compass: Annotated[str, Field(max_length=16)] | None = None
    inside_landmark: bool = False
    view_field: Annotated[list[Point], Field(min_length=2, max_length=2)] | None = None  # [[xmin,ymin],[xmax,ymax]]
    explored_fraction: Annotated[float, Field(ge=0.0, le=1.0)] | None = None  # of the search region
    text: Annotated[str, Field(max_length=2000)] = ""


class ObjectSummary(Message):
    """An HSG object node as the reasoner sees it."""

    schema_name = "object_summary"

    id: Annotated[str, Field(max_length=128)]
    object_class: ObjectClass = Field(alias="class")
    color: Color | None = None
    position: Point
    confidence: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0
    sightings: Annotated[int, Field(ge=0)] = 1


class ScmLayers(Message):
    """The SCM as arrays for the offline backend: a coarse explored grid and the object layer."""

    schema_name = "scm_layers"

    bounds: BoundsModel
    cell_m: Annotated[float, Field(gt=0.0, le=100.0)]
    width: Annotated[int, Field(ge=1, le=4096)]
    height: Annotated[int, Field(ge=1, le=4096)]
    explored_b64: B64  # np.packbits of a row-major (height, width) bool grid, row 0 = north edge
    objects: Annotated[list[ObjectSummary], Field(max_length=20_000)] = Field(default_factory=list)


class DecisionRequest(Message):
    """``POST /v1/decide`` on the reasoner."""

    schema_name = "decision_request"

    episode_id: EpisodeId
    step: Annotated[int, Field(ge=0, le=100_000)]
    stage: Strategy
    sub_goal: SubGoal
    instruction: InstructionText
    parsed: ParsedInstruction | None = None
    landmarks: Annotated[list[Landmark], Field(max_length=64)] = Field(default_factory=list)
    map_bounds: BoundsModel
    pose: Pose
    ground_level: Finite
    rationale: Rationale
    stage_steps: Annotated[int, Field(ge=0, le=100_000)] = 0  # steps spent in this stage so far
    # The poses flown in this stage, its first step first (the current pose may be left out). Search
    # derives what it has covered from these alone, so a decision is a function of its request: a
    # retried or re-run request, another replica or a restarted reasoner answers the same.
    stage_trail: Annotated[list[Pose], Field(max_length=MAX_TRAIL)] = Field(default_factory=list)
    scm: ScmLayers | None = None
    scm_png_b64: B64 | None = None
    camera_jpeg_b64: B64 | None = None
    max_actions: Annotated[int, Field(ge=1, le=MAX_ACTIONS_PER_DECISION)] = MAX_ACTIONS_PER_DECISION
    backend: Annotated[str, Field(max_length=32)] | None = None


class TokenUsage(Message):
    schema_name = "token_usage"

    calls: Annotated[int, Field(ge=0)] = 0
    prompt_tokens: Annotated[int, Field(ge=0)] = 0
    completion_tokens: Annotated[int, Field(ge=0)] = 0


class Decision(Message):
    """Reasoning text then up to 10 primitive actions (or a waypoint the orchestrator flies to)."""

    schema_name = "decision"

    reasoning: Annotated[str, Field(max_length=4000)] = ""
    actions: Annotated[list[Action], Field(max_length=MAX_ACTIONS_PER_DECISION)] = Field(default_factory=list)
    waypoint: Point | None = None
    stage_done: bool = False  # the policy judges the sub-goal's desired state reached
    coverage: Annotated[float, Field(ge=0.0, le=1.0)] | None = None  # Search: fraction of its area seen
    backend: Annotated[str, Field(max_length=32)] = "offline"
    fallback: Annotated[str, Field(max_length=500)] | None = None  # why the offline backend answered
    usage: TokenUsage = Field(default_factory=TokenUsage)
    op_chain: OpChain | None = None  # Localize: the chain for the memory service (also /v1/opchain)


class OpChainRequest(Message):
    """``POST /v1/opchain`` on the reasoner."""

    schema_name = "opchain_request"

    instruction: InstructionText
    landmarks: Annotated[list[Annotated[str, Field(max_length=200)]], Field(max_length=5000)] = Field(
        default_factory=list
    )
    backend: Annotated[str, Field(max_length=32)] | None = None
    episode_id: EpisodeId | None = None  # counts the LLM usage to this episode


class OpChainReply(Message):
    schema_name = "opchain_reply"

    chain: OpChain
    backend: Annotated[str, Field(max_length=32)] = "offline"
    fallback: Annotated[str, Field(max_length=500)] | None = None
    usage: TokenUsage = Field(default_factory=TokenUsage)
