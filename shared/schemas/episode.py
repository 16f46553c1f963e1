"""Episodes: the simulator's task API and the orchestrator's public API."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Annotated

from pydantic import Field, model_validator

from shared.schemas.actions import Action
from shared.schemas.base import EpisodeId, Finite, Message, Point, Pose, RunToken
from shared.schemas.instruction import InstructionText
from shared.schemas.priors import BoundsModel, GeoPriors
from shared.schemas.vocab import Difficulty, Split, Strategy

DatasetEpisodeId = Annotated[str, Field(min_length=3, max_length=200, pattern=r"^[A-Za-z0-9_.\-]+:\d+:\d+$")]
MapName = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.\-]+$")]


def dataset_episode_id(map_name: str, object_id: int, description_id: int) -> str:
    """CityNav's episode key (map, object, description) as one string."""
    return f"{map_name}:{object_id}:{description_id}"


class CustomTask(Message):
    """A task not in the dataset: a map, an instruction, a start pose (and a target for metrics)."""

    schema_name = "custom_task"

    map_name: MapName
    instruction: InstructionText
    start_pose: Pose
    target_position: Point | None = None
    reference_length_m: Annotated[float, Field(gt=0.0)] | None = None


# --- simulator -------------------------------------------------------------------------------


class SimEpisodeCreate(Message):
    """``POST /v1/episodes`` on the simulator."""

    schema_name = "sim_episode_create"

    episode_id: EpisodeId | None = None  # the run id shared by every service (orchestrator's)
    dataset_episode: DatasetEpisodeId | None = None
    custom: CustomTask | None = None
    altitude_m: Annotated[float, Field(ge=10.0, le=150.0)] | None = None  # start altitude override
    image_size: Annotated[int, Field(ge=64, le=2048)] = 512
    max_steps: Annotated[int, Field(ge=1, le=1000)] = 200
    gps_noise_m: Annotated[float, Field(ge=0.0, le=50.0)] = 0.0
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 0
    # False: the step-0 observation waits for a republish. The orchestrator first tells perception the
    # episode's labels; a frame published at creation would be detected with the default ones.
    publish_initial: bool = True
    # The run's token (issued by the orchestrator): every step and republish call of the episode
    # must carry it, and its observations do. None: an episode of a tool or test, not checked.
    run_token: RunToken | None = Field(default=None, repr=False)

    @model_validator(mode="after")
    def _one_source(self) -> SimEpisodeCreate:
        if (self.dataset_episode is None) == (self.custom is None):
            raise ValueError("give exactly one of dataset_episode or custom")
        return self


class SimEpisodeInfo(Message):
    """What the agent may know about a started episode (no ground-truth target)."""

    schema_name = "sim_episode"

    episode_id: EpisodeId
    dataset_episode: str | None = None
    map_name: str
    instruction: str
    start_pose: Pose
    ground_level: Finite
    image_size: int
    max_steps: int
    difficulty: Difficulty | None = None
    split: Split | None = None
    priors: GeoPriors


class SimEpisodeCheck(Message):
    """``POST /v1/episodes/check`` on the simulator: where an episode would start; nothing is created.

    The check runs the create path's own task resolution and geofence test, so an episode the check
    passes is one ``POST /v1/episodes`` accepts (load limits aside).
    """

    schema_name = "sim_episode_check"

    map_name: str
    start_pose: Pose
    ground_level: Finite
    min_altitude_m: Finite
    max_altitude_m: Finite


#: The step an action will produce; a retry of an action that already landed returns its result.
ExpectStep = Annotated[int, Field(ge=1, le=100_000)] | None


class StepRequest(Message):
    schema_name = "step_request"

    action: Action
    expect_step: ExpectStep = None  # idempotent retries (see Simulator.step)
    run_token: RunToken | None = Field(default=None, repr=False)  # the episode's, when it has one


class StepCall(Message):
    """Payload of the simulator's Zenoh step queryable (``shared.topics.sim_step_rpc``)."""

    schema_name = "step_call"

    episode_id: EpisodeId
    action: Action
    expect_step: ExpectStep = None
    run_token: RunToken | None = Field(default=None, repr=False)  # the episode's, when it has one


class RepublishCall(Message):
    """Payload of the simulator's Zenoh republish queryable (``shared.topics.sim_republish_rpc``)."""

    schema_name = "republish_call"

    episode_id: EpisodeId
    run_token: RunToken | None = Field(default=None, repr=False)  # the episode's, when it has one


class EvalInfo(Message):
    """Evaluator-only figures (never an input to the agent's decisions)."""

    schema_name = "eval_info"

    # True 2D distance to the target; only for logs, the viewer and the evaluator — an agent that
    # reads it is cheating. None for a custom task without a target.
    distance_to_goal: Annotated[float, Field(ge=0.0)] | None = None


class StepResult(Message):
    """The outcome of one action; ``pose`` is what the agent is told (GPS noise included)."""

    schema_name = "step_result"

    episode_id: EpisodeId
    step: int
    pose: Pose
    done: bool
    fenced: bool = False
    stopped: bool = False
    frame_url: str = ""
    evaluation: EvalInfo = Field(default_factory=EvalInfo)


class MapInfo(Message):
    """One entry of ``GET /v1/maps``."""

    schema_name = "map_info"

    name: str
    bounds: BoundsModel
    ground_level: Finite
    mpp: Annotated[float, Field(gt=0.0)]
    landmarks: int = 0
    episodes: dict[str, int] = Field(default_factory=dict)  # per split


class MapList(Message):
    schema_name = "map_list"

    dataset: str = ""
    maps: list[MapInfo] = Field(default_factory=list)


class DatasetEpisodeInfo(Message):
    """One dataset episode as listed by ``GET /v1/maps/{map}/episodes`` (no target position)."""

    schema_name = "dataset_episode"

    id: str
    map_name: str
    split: Split
    difficulty: Difficulty
    instruction: str
    start_pose: Pose
    reference_length_m: Annotated[float, Field(ge=0.0)] | None = None


class EpisodeList(Message):
    schema_name = "dataset_episode_list"

    map_name: str
    total: int
    items: list[DatasetEpisodeInfo] = Field(default_factory=list)


class EpisodeMetrics(Message):
    """NE, SR, OSR, SPL exactly as ARCHITECTURE §3 defines them (see docs/metrics.md)."""

    schema_name = "metrics"

    ne: Annotated[float, Field(ge=0.0)]
    success: bool
    oracle_success: bool
    spl: Annotated[float, Field(ge=0.0, le=1.0)]
    path_length: Annotated[float, Field(ge=0.0)]
    reference_length: Annotated[float, Field(ge=0.0)]
    steps: Annotated[int, Field(ge=0)]
    stopped: bool
    done: bool = False  # STOP or the step limit; success is only possible once done
    start_distance: Annotated[float, Field(ge=0.0)] = 0.0
    distances: list[float] = Field(default_factory=list)  # distance to goal per pose, start included


# --- orchestrator (public API) ---------------------------------------------------------------


class AgentKind(StrEnum):
    GEONAV = "geonav"
    GREEDY = "greedy"
    RANDOM = "random"


class Ablation(StrEnum):
    NO_SCM = "no_scm"
    NO_HSG = "no_hsg"
    NO_MNS = "no_mns"


class EpisodeState(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    FINISHED = "finished"
    FAILED = "failed"
    CANCELLED = "cancelled"


class EpisodeRequest(Message):
    """``POST /v1/episodes``: a dataset episode, or a custom task on a map."""

    schema_name = "episode_request"

    dataset_episode: DatasetEpisodeId | None = None
    custom: CustomTask | None = None
    priors: GeoPriors | None = None  # overrides the map's landmarks for a custom task
    agent: AgentKind = AgentKind.GEONAV
    ablations: Annotated[list[Ablation], Field(max_length=3)] = Field(default_factory=list)
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 0
    max_steps: Annotated[int, Field(ge=1, le=200)] = 200
    altitude_m: Annotated[float, Field(ge=10.0, le=150.0)] | None = None
    reasoner_backend: Annotated[str, Field(max_length=32, pattern=r"^[a-z0-9_\-]+$")] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> EpisodeRequest:
        if (self.dataset_episode is None) == (self.custom is None):
            raise ValueError("give exactly one of dataset_episode or custom")
        if self.priors is not None and self.custom is None:
            raise ValueError("priors can only override a custom task's landmarks")
        return self


class EpisodeAccepted(Message):
    schema_name = "episode_accepted"

    id: EpisodeId
    status: EpisodeState
    url: str


class EpisodeView(Message):
    """``GET /v1/episodes/{id}``."""

    schema_name = "episode"

    id: EpisodeId
    status: EpisodeState
    agent: AgentKind
    ablations: list[Ablation] = Field(default_factory=list)
    dataset_episode: str | None = None
    map_name: str | None = None
    difficulty: Difficulty | None = None
    instruction: str | None = None
    stage: Strategy | None = None
    step: int = 0
    pose: Pose | None = None
    distance_to_goal: Finite | None = None
    metrics: EpisodeMetrics | None = None
    reasoner_calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    fallbacks: int = 0
    attempts: int = 0
    error: str | None = None
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None


class EpisodePage(Message):
    schema_name = "episode_page"

    items: list[EpisodeView]
    next_cursor: str | None = None
