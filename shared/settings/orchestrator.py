"""Orchestrator settings (``GEONAV_ORCHESTRATOR_*``; the API token is ``GEONAV_API_TOKEN``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import AliasChoices, Field, SecretStr
from pydantic_settings import SettingsConfigDict

from shared.settings import ServiceSettings


class OrchestratorSettings(ServiceSettings):
    model_config = SettingsConfigDict(
        env_prefix="GEONAV_ORCHESTRATOR_", extra="forbid", env_nested_delimiter="__", populate_by_name=True
    )

    port: Annotated[int, Field(ge=0, le=65535)] = 8105
    api_token: SecretStr | None = Field(
        default=None, validation_alias=AliasChoices("GEONAV_API_TOKEN", "GEONAV_ORCHESTRATOR_API_TOKEN")
    )
    simulator_url: str = "http://127.0.0.1:8101"
    perception_url: str = "http://127.0.0.1:8102"
    memory_url: str = "http://127.0.0.1:8103"
    reasoner_url: str = "http://127.0.0.1:8104"
    db_path: Path | None = None  # default: <data_dir>/orchestrator.sqlite
    #: ``postgresql://user:password@host/db`` shares the episode state between replicas; unset, the
    #: SQLite file above (a secret: it may carry the database password)
    database_url: SecretStr | None = None
    #: This replica's name in the episode leases: stable across its restarts (the pod name in
    #: Kubernetes), distinct between replicas sharing a database.
    owner_id: Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9._:-]+$")] = "orchestrator"
    #: An episode whose lease is not renewed this long is taken over by another replica (re-run from
    #: the start); renewed every third of it.
    lease_s: Annotated[float, Field(ge=1.0, le=3600.0)] = 15.0
    claim_poll_s: Annotated[float, Field(gt=0.0, le=60.0)] = 1.0  # how often the store is asked for work
    parallel_episodes: Annotated[int, Field(ge=1, le=256)] = 4
    queue_size: Annotated[int, Field(ge=1, le=100_000)] = 256
    decision_interval: Annotated[int, Field(ge=1, le=200)] = 10
    step_timeout_s: Annotated[float, Field(gt=0.0, le=600.0)] = 10.0  # until a step's detections are applied
    step_retries: Annotated[int, Field(ge=0, le=20)] = 5  # republish the frame this many times, then fail
    #: How long a restarting service or router is ridden out: retried calls, and the down time of
    #: memory a step waits through (it resumes when memory is ready again; lost-frame retries unspent).
    dependency_retry_s: Annotated[float, Field(ge=0.0, le=3600.0)] = 60.0
    #: At submission the simulator is asked whether the episode can start (unknown map or episode →
    #: 404, start outside the fence → 422); one that cannot answer this fast refuses nothing.
    submit_check_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 2.0
    use_bus_step: bool = True  # step over a Zenoh query (fast path); HTTP otherwise
    navigate_budget: Annotated[int, Field(ge=1, le=1000)] = 120  # steps before Navigate is cut short
    search_budget: Annotated[int, Field(ge=1, le=1000)] = 100  # steps of Search before Localize is forced
    localize_reserve: Annotated[int, Field(ge=0, le=200)] = 30  # steps kept for the final approach
    navigate_radius_m: Annotated[float, Field(gt=0.0)] = 50.0  # Navigate → Search switch distance
    #: An unrelaxed full-chain match ends Search once this share of the search area was seen: earlier,
    #: "the white car in a driveway on Holly Road" matches the first white car of the road (measured:
    #: 0.2 → 0.5 raised SR on seeds 202/303 by 2/4 points at equal SPL).
    strict_match_min_coverage: Annotated[float, Field(ge=0.0, le=1.0)] = 0.5
    #: ... but a count ("the 4th house from X") is only trustworthy once most of the row was seen
    strict_match_min_coverage_ordinal: Annotated[float, Field(ge=0.0, le=1.0)] = 0.85
    #: ... and only when the memory is this sure of its answer (QueryResult.match_confidence = fit ×
    #: margin over the runner-up; 0 = any object answer ends Search, the behaviour before it). 0.6
    #: (every step strict, runner-up ≥ 1.4 nats behind; set from the evidence weights) was measured in
    #: navigation against 0 (geonav bench nav --blocks 2 --split val_unseen --agents geonav, grid/
    #: classic/plain): seed 3 SR 32.1 vs 39.3 %, SPL 22.2 vs 28.9 (n=28); seed 7 SR 40.0 vs 44.0 %,
    #: SPL 23.5 vs 28.1 (n=25). 0.6 won no episode that 0 lost, lost 3, and searched 14-18 steps longer
    #: per episode, so 0 is kept. The worlds looked at are in docs/tuning-ledger.md.
    search_stop_confidence: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    reasoner_deadline_s: Annotated[float, Field(gt=0.0, le=600.0)] = 20.0
    reasoner_give_up_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 60.0  # then the offline backend
    max_body_bytes: Annotated[int, Field(ge=1024, le=100_000_000)] = 1_000_000
    cors_origins: list[str] = Field(default_factory=list)

    def resolved_db_path(self) -> Path:
        return self.db_path if self.db_path is not None else self.data_dir / "orchestrator.sqlite"
