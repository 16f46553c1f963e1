"""Simulator settings (``GEONAV_SIMULATOR_*``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import SettingsConfigDict

from shared.schemas.observation import FrameEncoding
from shared.settings import ServiceSettings


class SimulatorSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_SIMULATOR_", extra="forbid", env_nested_delimiter="__")

    port: Annotated[int, Field(ge=0, le=65535)] = 8101
    #: Dataset root in the CityNav layout; when absent, a synthetic world is generated into it.
    world_dir: Path | None = None
    #: Dataset implementation (``citynav`` reads ``world_dir``; ``synthetic`` generates in memory only).
    dataset: Annotated[str, Field(pattern=r"^[a-z0-9_\-]{1,32}$")] = "citynav"
    #: Generate a synthetic world into ``world_dir`` on first start when the directory is absent.
    generate_if_missing: bool = True
    generate_seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 7
    generate_blocks: Annotated[int, Field(ge=1, le=64)] = 4
    generate_size_m: Annotated[float, Field(ge=120.0, le=1000.0)] = 400.0
    generate_mpp: Annotated[float, Field(ge=0.05, le=1.0)] = 0.2
    #: Layout family, render style and annotator voice of a generated world (``geonav world generate --help``).
    generate_family: Annotated[str, Field(pattern=r"^[a-z0-9_]{1,32}$")] = "grid"
    generate_style: Annotated[str, Field(pattern=r"^[a-z0-9_]{1,32}$")] = "classic"
    generate_voice: Annotated[str, Field(pattern=r"^[a-z0-9_]{1,32}$")] = "plain"
    #: CityRefer box sizes for the generator (default: the table shipped in services/simulator/synth/data).
    sizes_csv: Path | None = None
    #: ``citynav_map_metadata.json`` for a real CityNav release without ``rgbd/<map>.json`` files.
    metadata_file: Path | None = None
    #: Decode every orthophoto before /health turns ready (a real 40-map release needs ~2 GB; turn off there).
    preload_rasters: bool = True
    frame_encoding: FrameEncoding = FrameEncoding.RAW
    jpeg_quality: Annotated[int, Field(ge=10, le=100)] = 90
    image_size: Annotated[int, Field(ge=64, le=2048)] = 512
    max_episodes: Annotated[int, Field(ge=1, le=100_000)] = 1000  # live episodes kept in memory
    #: σ (intensity levels) of the per-frame sensor noise, drawn per (episode seed, step); 0 turns it off.
    frame_noise_sigma: Annotated[float, Field(ge=0.0, le=50.0)] = 3.0
    publish_observations: bool = True  # put every step's observation on Zenoh
    #: Hold each frame for the assigned worker to fetch (``topics.frame``) instead of putting it on
    #: the observation: it then crosses the router once and never the dispatcher, at the price of one
    #: more round trip; off, on one host shared memory makes the inline relay as fast or faster.
    frames_by_reference: bool = False
    #: ``postgresql://…`` logs each episode's create body and actions in a database shared by
    #: simulator replicas, under a lease per episode (services/simulator/durable.py); unset, episodes
    #: live in this process only (a secret: it may carry the database password)
    database_url: SecretStr | None = None
    #: This replica's name in the episode leases: stable across its restarts, distinct between replicas.
    owner_id: Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9._:-]+$")] = "simulator"
    #: An episode whose lease is not renewed this long may be taken over by another replica, which
    #: replays it from the shared log; renewed every third of it.
    lease_s: Annotated[float, Field(ge=1.0, le=3600.0)] = 10.0
    #: Where this replica's HTTP API answers for the other replicas (in Kubernetes the pod's own DNS
    #: name under the headless Service): an HTTP ask for one of its episodes reaching another replica
    #: is forwarded here. Unset, that replica answers 409 naming the owner.
    advertise_url: str | None = None

    @field_validator("database_url", mode="before")
    @classmethod
    def _empty_is_unset(cls, v: object) -> object:
        """An empty value is no database (a compose file passes ``${VAR:-}`` when unset)."""
        return None if v == "" else v

    def resolved_world_dir(self) -> Path:
        return self.world_dir if self.world_dir is not None else self.data_dir / "world"
