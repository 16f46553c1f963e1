"""What the orchestrator keeps durably about episodes, independent of the database that keeps it.

Every accepted episode, its status, events and result: an episode row is committed before
``POST /v1/episodes`` answers 202, so an accepted episode survives a ``kill -9``. Events (one per
step and per decision) are appended in small batches; after a restart an interrupted episode is
re-run from the start and its events are rewritten, so a partial batch lost in a crash costs nothing.

Two implementations (:mod:`.sqlite`, the embedded default, and :mod:`.postgres`, shared by
replicas) run the same SQL (:mod:`.sql`); this module holds what does not depend on SQL at all.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, Protocol

from pydantic import ValidationError

from shared.errors import InvalidInput
from shared.schemas import EpisodeMetrics, EpisodeRequest, EpisodeState, EpisodeView

ACTIVE = (EpisodeState.QUEUED.value, EpisodeState.RUNNING.value)
INFO_FIELDS = frozenset({"map_name", "difficulty", "instruction", "stage", "step", "pose", "distance", "usage"})


def body_hash(request: EpisodeRequest) -> str:
    return hashlib.sha256(request.model_dump_json().encode()).hexdigest()


@dataclass(frozen=True)
class Event:
    seq: int
    kind: str  # "step" | "decision" | "stage" | "status"
    data: dict[str, Any]


def storable(request: EpisodeRequest) -> str:
    """The request's stored JSON; InvalidInput when it does not validate again.

    Stored, such a request would turn every read of the episode list into a 500 (a non-finite
    number serialises as null).
    """
    stored = request.model_dump_json()
    try:
        EpisodeRequest.model_validate_json(stored)
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(p) for p in e["loc"])
        raise InvalidInput(f"{where}: the request cannot be stored faithfully ({e['msg']})") from None
    return stored


def _ts(v: float | None) -> datetime | None:
    return None if v is None else datetime.fromtimestamp(v, UTC)


def view_of(row: Mapping[str, Any]) -> EpisodeView:
    """An episode row (any dialect: columns by name) as the API's view."""
    usage = json.loads(row["usage"]) if row["usage"] else {}
    request = EpisodeRequest.model_validate_json(row["request"])
    return EpisodeView(
        id=row["id"],
        status=EpisodeState(row["status"]),
        agent=row["agent"],
        ablations=request.ablations,
        dataset_episode=row["dataset_episode"],
        map_name=row["map_name"],
        difficulty=row["difficulty"],
        instruction=row["instruction"],
        stage=row["stage"],
        step=row["step"],
        pose=json.loads(row["pose"]) if row["pose"] else None,
        distance_to_goal=row["distance"],
        metrics=EpisodeMetrics.model_validate_json(row["metrics"]) if row["metrics"] else None,
        reasoner_calls=int(usage.get("calls", 0)),
        prompt_tokens=int(usage.get("prompt_tokens", 0)),
        completion_tokens=int(usage.get("completion_tokens", 0)),
        fallbacks=int(usage.get("fallbacks", 0)),
        attempts=row["attempts"],
        error=row["error"],
        created_at=_ts(row["created_at"]) or datetime.now(UTC),
        started_at=_ts(row["started_at"]),
        finished_at=_ts(row["finished_at"]),
    )


class EpisodeStore(Protocol):
    """The orchestrator's durable episode state (API, run pool and event hub use only this)."""

    def close(self) -> None: ...

    def find_idempotent(self, idem_key: str, request: EpisodeRequest) -> EpisodeView | None: ...

    def storable(self, request: EpisodeRequest) -> str: ...

    def insert(self, episode_id: str, request: EpisodeRequest, *, idem_key: str | None) -> EpisodeView: ...

    def get(self, episode_id: str) -> EpisodeView: ...

    def request_of(self, episode_id: str) -> EpisodeRequest: ...

    def page(
        self, *, status: EpisodeState | None, limit: int, cursor: int | None
    ) -> tuple[list[EpisodeView], int | None]: ...

    def count_active(self) -> int: ...

    def unfinished(self) -> list[str]: ...

    def mark_running(self, episode_id: str) -> int: ...

    def update_info(self, episode_id: str, *, owner: str | None = None, **fields: Any) -> None: ...

    def finish(
        self,
        episode_id: str,
        status: EpisodeState,
        *,
        metrics: EpisodeMetrics | None = None,
        error: str | None = None,
        owner: str | None = None,
    ) -> bool: ...

    def status_of(self, episode_id: str) -> EpisodeState: ...

    def append_events(self, episode_id: str, events: Iterable[Event], *, owner: str | None = None) -> None: ...

    def events(self, episode_id: str, *, after: int = -1, kinds: tuple[str, ...] | None = None) -> list[Event]: ...

    def claim(self, owner: str, *, lease_s: float, limit: int) -> list[str]: ...

    def renew(self, owner: str, *, lease_s: float, only: Collection[str] | None = None) -> list[str]: ...

    def any_claimable(self) -> bool: ...

    def release(self, owner: str, episode_id: str) -> None: ...

    def schema_version(self) -> int: ...
