"""Memory settings (``GEONAV_MEMORY_*``; nested groups as ``GEONAV_MEMORY_RULES__ADJACENT_M`` etc.).

The rule thresholds default to the reference implementation's values where it has them (landmark
adjacency 20 m, the 20/35 m cut-offs); the others are ours and documented next to each field.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, SecretStr, field_validator
from pydantic_settings import SettingsConfigDict

from shared.settings import ServiceSettings

Metres = Annotated[float, Field(gt=0.0, le=10_000.0)]
Degrees = Annotated[float, Field(ge=0.0, le=180.0)]


class MergeParams(BaseModel):
    """Node merging besides γ, ρ, σ (the flat ``merge_*`` fields): the spatial gate and fallbacks."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # The gate: the footprints overlap by at least this fraction of the smaller one, or the
    # centroids are closer than half the shorter object's length (two cars side by side are ~2.6 m
    # apart, more than half a car length, and do not overlap: they stay two nodes).
    min_overlap: Annotated[float, Field(gt=0.0, le=1.0)] = 0.25
    half_length_factor: Annotated[float, Field(gt=0.0, le=2.0)] = 0.5
    # Physical exclusion: a car-sized sighting covering this much of a node is that node even when
    # S ≤ ρ (a colour misread); set above 1 to follow S strictly.
    exclusive_overlap: Annotated[float, Field(gt=0.0, le=2.0)] = 0.6
    # A node republishes its position (and so recomputes its edges) when its running estimate moved
    # by more than this; re-sightings that only refine it by centimetres change nothing else.
    republish_m: Annotated[float, Field(ge=0.0, le=5.0)] = 0.25
    # Semantic similarity when a detection or node has no embedding: colour agreement instead.
    colour_same: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0
    colour_related: Annotated[float, Field(ge=0.0, le=1.0)] = 0.9
    colour_different: Annotated[float, Field(ge=0.0, le=1.0)] = 0.5


class RelationParams(BaseModel):
    """Rule edges (landmark→object, object→object, landmark→landmark)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # landmark → object (reference: contains / adjacent < 20 m / near_corner < 35 m / direction)
    contains_min_fraction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5  # of the object's area
    landmark_adjacent_m: Metres = 20.0
    # The reference's near_corner is a 20–35 m distance band that never looks at corners; ours is
    # "within this distance of a corner vertex" (turn ≥ corner_min_turn_deg), inside or outside.
    corner_radius_m: Metres = 10.0
    corner_max_gap_m: Metres = 35.0
    corner_min_turn_deg: Degrees = 30.0
    # Direction edges from the nearest boundary point (not the centroid: a long road's centroid is
    # far from most cars beside it). The reference draws them to every landmark; we bound them.
    landmark_direction_m: Metres = 100.0
    # object ↔ object
    object_adjacent_m: Metres = 2.0  # boundary gap
    object_direction_m: Metres = 8.0  # centroid distance for the 8 direction edges
    across_min_m: Metres = 8.5  # along-axis centroid offset of cars facing each other over an aisle
    across_max_m: Metres = 15.0
    across_lateral_m: Metres = 2.5
    # parking rows (vehicles only): near-parallel, aligned side by side or nose to tail
    row_heading_tol_deg: Degrees = 20.0
    row_side_spacing_m: Metres = 6.0  # centroid spacing along the row for side-by-side cars (one empty bay)
    row_side_offset_m: Metres = 1.5  # offset along the cars' own axis
    row_inline_gap_m: Metres = 3.5  # bumper gap for nose-to-tail cars
    row_inline_offset_m: Metres = 1.0
    # query-time geometry
    near_m: Metres = 15.0
    between_max_m: Metres = 10.0
    between_min_angle_deg: Degrees = 135.0


class ScmParams(BaseModel):
    """Schematic cognitive map rasters and rendering."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    explored_cell_m: Annotated[float, Field(gt=0.0, le=20.0)] = 1.0  # the render raster
    layers_cell_m: Annotated[float, Field(gt=0.0, le=100.0)] = 2.0  # ScmLayers default
    default_size: Annotated[int, Field(ge=64, le=4096)] = 1024
    png_compression: Annotated[int, Field(ge=0, le=9)] = 3
    max_object_labels: Annotated[int, Field(ge=0, le=10_000)] = 80
    outline_limit: Annotated[int, Field(ge=0)] = 3000  # outline objects when at most this many are visible


class MemorySettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_MEMORY_", extra="forbid", env_nested_delimiter="__")

    port: Annotated[int, Field(ge=0, le=65535)] = 8103
    db_path: Path | None = None  # default: <data_dir>/memory.sqlite
    #: ``postgresql://…`` keeps the log, snapshots and episode leases in a database shared by memory
    #: replicas (services/memory/pgstore.py); unset, the SQLite file above and one replica (a secret:
    #: it may carry the database password)
    database_url: SecretStr | None = None
    #: This replica's name in the episode leases: stable across its restarts (the pod name in
    #: Kubernetes), distinct between replicas sharing a database.
    owner_id: Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9._:-]+$")] = "memory"
    #: An episode whose lease is not renewed this long may be taken over by another replica, which
    #: rebuilds it from the shared log; renewed every third of it.
    lease_s: Annotated[float, Field(ge=1.0, le=3600.0)] = 10.0
    #: Where this replica's HTTP API answers for the other replicas (in Kubernetes the pod's own DNS
    #: name): an HTTP ask for one of its episodes reaching another replica is forwarded here. Unset,
    #: that replica answers 409 naming the owner.
    advertise_url: str | None = None
    merge_gamma: Annotated[float, Field(ge=0.0, le=1.0)] = 0.95  # γ: weight of the semantic term of S
    merge_rho: Annotated[float, Field(ge=0.0, le=1.0)] = 0.8  # ρ: merge when S exceeds it
    merge_sigma_m: Annotated[float, Field(gt=0.0)] = 10.0  # σ of the spatial term exp(−d²/σ²)
    merge: MergeParams = Field(default_factory=MergeParams)
    rules: RelationParams = Field(default_factory=RelationParams)
    scm: ScmParams = Field(default_factory=ScmParams)
    # persistence: every applied batch is committed before its ack; a snapshot every N steps
    # makes restarts replay at most N batches per episode.
    snapshot_every: Annotated[int, Field(ge=1, le=100_000)] = 25
    # NORMAL survives kill -9 of the process, FULL also a power loss, at an fsync per step (store.py)
    sqlite_synchronous: Literal["NORMAL", "FULL"] = "NORMAL"
    max_buffered_steps: Annotated[int, Field(ge=1, le=10_000)] = 64  # future steps held per episode
    # a query on a graph of at most this many objects runs on the event loop (manager.py: why)
    inline_query_objects: Annotated[int, Field(ge=0, le=1_000_000)] = 1_000
    max_body_bytes: Annotated[int, Field(ge=1024)] = 32 * 1024 * 1024  # HTTP request body limit (413 above)

    @field_validator("database_url", mode="before")
    @classmethod
    def _empty_is_unset(cls, v: object) -> object:
        """An empty value is no database (compose passes ``${MEMORY_DATABASE_URL:-}`` when unset)."""
        return None if v == "" else v

    def resolved_db_path(self) -> Path:
        return self.db_path if self.db_path is not None else self.data_dir / "memory.sqlite"
