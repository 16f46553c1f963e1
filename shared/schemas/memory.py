"""Memory service messages: episode init, applied-step acknowledgements, scene-graph nodes."""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated

from pydantic import Field

from shared.schemas.base import EpisodeId, Finite, Message, Point, RunToken
from shared.schemas.priors import GeoPriors


class Layer(StrEnum):
    """HSG layers, top to bottom (Spark-DSG style named layers)."""

    BLOCK = "block"
    LANDMARK = "landmark"
    OBJECT = "object"


class MemoryEpisodeInit(Message):
    """``POST /v1/episodes/{id}`` on memory: initialise the SCM and HSG from the priors."""

    schema_name = "memory_init"

    priors: GeoPriors
    hsg_enabled: bool = True
    scm_enabled: bool = True
    first_step: Annotated[int, Field(ge=0, le=100_000)] = 0  # the step of the episode's first batch
    # The run's token (issued by the orchestrator): detections whose envelope does not carry it are
    # dropped, and acks carry it back. None: an episode of a tool or test, not checked.
    run_token: RunToken | None = Field(default=None, repr=False)


class AppliedAck(Message):
    """Published by memory once a step's detections are durably logged (the step is then complete):
    every read of the episode after the ack sees them applied. ``objects_total`` counts the object
    nodes when the ack was made: on the bus that is before the step's own detections are folded in
    (the ack does not wait for the apply), in an HTTP reply after them."""

    schema_name = "applied"

    episode_id: EpisodeId
    step: Annotated[int, Field(ge=0, le=100_000)]
    detections: Annotated[int, Field(ge=0)] = 0
    objects_total: Annotated[int, Field(ge=0)] = 0
    duplicate: bool = False  # the step had been applied before; nothing changed
    buffered: bool = False  # (HTTP only) a future step, held until the steps before it are applied


class SceneNode(Message):
    """An HSG node as served in node-link JSON (embeddings omitted unless asked for)."""

    schema_name = "scene_node"

    id: Annotated[str, Field(max_length=256)]
    layer: Layer
    object_type: Annotated[str, Field(max_length=64)]
    name: Annotated[str, Field(max_length=200)] | None = None
    bbox: Annotated[list[Finite], Field(min_length=4, max_length=4)]  # [xmin, ymin, xmax, ymax] world m
    position: Point
    color: Annotated[str, Field(max_length=32)] | None = None
    confidence: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0
    first_seen: int = -1
    last_seen: int = -1
    sightings: Annotated[int, Field(ge=0)] = 0
    attributes: dict[str, str] = Field(default_factory=dict)
    polygon: list[Point] | None = None  # world outline, when asked for (``?polygons=true``)
    embedding: list[Finite] | None = None  # the merged feature vector, when asked for (``?embeddings=true``)


class SceneEdge(Message):
    schema_name = "scene_edge"

    source: str
    target: str
    relation: str


class SceneGraphView(Message):
    """``GET /v1/episodes/{id}/hsg``: node-link JSON of the HSG."""

    schema_name = "scene_graph"

    episode_id: EpisodeId
    nodes: list[SceneNode] = Field(default_factory=list)
    edges: list[SceneEdge] = Field(default_factory=list)
    counts: dict[str, int] = Field(default_factory=dict)


class MemorySummary(Message):
    """``GET /v1/episodes/{id}/summary`` (and the reply of the init): what memory holds for an episode."""

    schema_name = "memory_summary"

    episode_id: EpisodeId
    map_name: str
    hsg_enabled: bool = True
    scm_enabled: bool = True
    created: bool = False  # (init reply) the episode did not exist before this request
    first_step: int = 0
    last_applied_step: int | None = None
    next_step: int = 0
    buffered_steps: list[int] = Field(default_factory=list)
    nodes_per_layer: dict[str, int] = Field(default_factory=dict)
    edges: Annotated[int, Field(ge=0)] = 0
    edges_per_relation: dict[str, int] = Field(default_factory=dict)
    objects_per_class: dict[str, int] = Field(default_factory=dict)
    poses: Annotated[int, Field(ge=0)] = 0
    explored_m2: Annotated[float, Field(ge=0.0)] = 0.0
