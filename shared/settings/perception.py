"""Perception settings: the dispatcher service (``GEONAV_PERCEPTION_*``) and workers (``GEONAV_WORKER_*``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from shared.settings import BusSettings, ServiceSettings, default_instance_id


class PerceptionSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_PERCEPTION_", extra="forbid", env_nested_delimiter="__")

    port: Annotated[int, Field(ge=0, le=65535)] = 8102
    job_timeout_s: Annotated[float, Field(gt=0.0, le=600.0)] = 30.0  # backstop; liveliness is faster
    max_inflight_per_worker: Annotated[int, Field(ge=1, le=64)] = 2
    max_attempts: Annotated[int, Field(ge=1, le=20)] = 5
    #: Frames accepted but not yet answered (queued + in flight); beyond it the frame subscription
    #: backs up and then drops (the orchestrator asks the simulator to republish a lost frame).
    max_pending: Annotated[int, Field(ge=1, le=100_000)] = 512
    frame_queue: Annotated[int, Field(ge=1, le=10_000)] = 64  # bus-side queue of raw frames
    max_episodes: Annotated[int, Field(ge=1, le=1_000_000)] = 10_000  # per-episode label configs kept
    retry_backoff_s: Annotated[float, Field(ge=0.0, le=10.0)] = 0.05  # pause before re-dispatching a frame
    #: Consecutive failed jobs (an error, unreadable or missing reply; a refusal another worker
    #: disproved) that quarantine a worker until its trial job succeeds.
    breaker_failures: Annotated[int, Field(ge=1, le=100)] = 3
    breaker_backoff_s: Annotated[float, Field(gt=0.0, le=600.0)] = 1.0  # quarantine before the first trial job
    breaker_max_backoff_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 30.0  # doubles per failed trial up to this

    @model_validator(mode="after")
    def _backoff_in_order(self) -> PerceptionSettings:
        if self.breaker_max_backoff_s < self.breaker_backoff_s:
            raise ValueError("breaker_max_backoff_s must be at least breaker_backoff_s")
        return self


class PerceptionWorkerSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_WORKER_", extra="forbid", env_nested_delimiter="__")

    worker_id: str = Field(default_factory=default_instance_id)
    backend: str = "classical"
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=0, le=65535)] = 0  # 0 = no HTTP (metrics then via the dispatcher)
    device: Literal["auto", "cpu", "cuda"] = "auto"
    require_cuda: bool = False
    gdino_dir: Path | None = None
    sam_dir: Path | None = None
    box_threshold: Annotated[float, Field(ge=0.0, le=1.0)] = 0.20
    text_threshold: Annotated[float, Field(ge=0.0, le=1.0)] = 0.25
    max_box_side_m: Annotated[float, Field(gt=0.0)] = 50.0
    max_box_area_m2: Annotated[float, Field(gt=0.0)] = 3000.0
    max_detections: Annotated[int, Field(ge=1, le=2000)] = 300  # per frame, highest scores kept
    batch_size: Annotated[int, Field(ge=1, le=64)] = 1
    batch_wait_ms: Annotated[float, Field(ge=0.0, le=1000.0)] = 2.0  # how long a batch waits to fill up
    torch_threads: Annotated[int, Field(ge=1, le=256)] = 1
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    bus: BusSettings = Field(default_factory=BusSettings)
