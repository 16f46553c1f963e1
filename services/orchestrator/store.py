"""Durable episode state in SQLite (WAL): every accepted episode, its status, events and result.

An episode row is committed before ``POST /v1/episodes`` answers 202, so an accepted episode survives
a ``kill -9``. Events (one per step and per decision) are appended in small batches; after a restart
an interrupted episode is re-run from the start and its events are rewritten, so a partial batch
lost in a crash costs nothing. Calls are short and run on the event loop (WAL, synchronous=NORMAL).
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from shared.errors import Conflict, InvalidInput, NotFound
from shared.schemas import EpisodeMetrics, EpisodeRequest, EpisodeState, EpisodeView

SCHEMA = """
CREATE TABLE IF NOT EXISTS episodes (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT UNIQUE NOT NULL,
    request TEXT NOT NULL,
    status TEXT NOT NULL,
    agent TEXT NOT NULL,
    dataset_episode TEXT,
    map_name TEXT,
    difficulty TEXT,
    instruction TEXT,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    attempts INTEGER NOT NULL DEFAULT 0,
    stage TEXT,
    step INTEGER NOT NULL DEFAULT 0,
    pose TEXT,
    distance REAL,
    metrics TEXT,
    usage TEXT,
    error TEXT,
    idem_key TEXT UNIQUE,
    idem_hash TEXT
);
CREATE INDEX IF NOT EXISTS episodes_status ON episodes(status, seq);
CREATE TABLE IF NOT EXISTS events (
    episode_id TEXT NOT NULL,
    seq INTEGER NOT NULL,
    kind TEXT NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (episode_id, seq)
);
"""

ACTIVE = (EpisodeState.QUEUED.value, EpisodeState.RUNNING.value)


def body_hash(request: EpisodeRequest) -> str:
    return hashlib.sha256(request.model_dump_json().encode()).hexdigest()


@dataclass(frozen=True)
class Event:
    seq: int
    kind: str  # "step" | "decision" | "stage" | "status"
    data: dict[str, Any]


def _ts(v: float | None) -> datetime | None:
    return None if v is None else datetime.fromtimestamp(v, UTC)


class EpisodeStore:
    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute("PRAGMA busy_timeout=5000")
        self._db.executescript(SCHEMA)

    def close(self) -> None:
        self._db.close()

    # --- episodes ---------------------------------------------------------------------------

    def find_idempotent(self, idem_key: str, request: EpisodeRequest) -> EpisodeView | None:
        """The episode accepted earlier under this key; a different body under the same key is a 409."""
        row = self._db.execute("SELECT * FROM episodes WHERE idem_key = ?", (idem_key,)).fetchone()
        if row is None:
            return None
        if row["idem_hash"] != body_hash(request):
            raise Conflict("Idempotency-Key was already used with a different request body")
        return self._view(row)

    @staticmethod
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

    def insert(self, episode_id: str, request: EpisodeRequest, *, idem_key: str | None) -> EpisodeView:
        """Insert a queued episode; committed when this returns (before the 202 goes out).

        A request that cannot be stored faithfully is refused (:meth:`storable`).
        """
        stored = self.storable(request)
        digest = body_hash(request)
        self._db.execute(
            "INSERT INTO episodes (id, request, status, agent, dataset_episode, map_name, instruction, created_at,"
            " idem_key, idem_hash) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                episode_id,
                stored,
                EpisodeState.QUEUED.value,
                request.agent.value,
                request.dataset_episode,
                request.custom.map_name if request.custom else (request.dataset_episode or "").split(":")[0] or None,
                request.custom.instruction if request.custom else None,
                time.time(),
                idem_key,
                digest if idem_key is not None else None,
            ),
        )
        return self.get(episode_id)

    def get(self, episode_id: str) -> EpisodeView:
        row = self._db.execute("SELECT * FROM episodes WHERE id = ?", (episode_id,)).fetchone()
        if row is None:
            raise NotFound(f"episode {episode_id!r} not found")
        return self._view(row)

    def request_of(self, episode_id: str) -> EpisodeRequest:
        row = self._db.execute("SELECT request FROM episodes WHERE id = ?", (episode_id,)).fetchone()
        if row is None:
            raise NotFound(f"episode {episode_id!r} not found")
        return EpisodeRequest.model_validate_json(row["request"])

    def page(
        self, *, status: EpisodeState | None, limit: int, cursor: int | None
    ) -> tuple[list[EpisodeView], int | None]:
        """Newest first; ``cursor`` is the ``seq`` to continue below."""
        sql = "SELECT * FROM episodes WHERE 1=1"
        args: list[Any] = []
        if status is not None:
            sql += " AND status = ?"
            args.append(status.value)
        if cursor is not None:
            sql += " AND seq < ?"
            args.append(cursor)
        sql += " ORDER BY seq DESC LIMIT ?"
        args.append(limit + 1)
        rows = self._db.execute(sql, args).fetchall()
        more = len(rows) > limit
        rows = rows[:limit]
        return [self._view(r) for r in rows], (rows[-1]["seq"] if more and rows else None)

    def count_active(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM episodes WHERE status IN (?, ?)", ACTIVE).fetchone()[0])

    def unfinished(self) -> list[str]:
        """Queued and interrupted episodes in acceptance order (restart recovery)."""
        rows = self._db.execute("SELECT id FROM episodes WHERE status IN (?, ?) ORDER BY seq", ACTIVE).fetchall()
        return [r["id"] for r in rows]

    def mark_running(self, episode_id: str) -> int:
        """Start (or restart) an attempt; events of an earlier attempt are discarded."""
        with self._db:
            self._db.execute("BEGIN")
            self._db.execute("DELETE FROM events WHERE episode_id = ?", (episode_id,))
            self._db.execute(
                "UPDATE episodes SET status = ?, started_at = ?, attempts = attempts + 1, step = 0, stage = NULL,"
                " error = NULL WHERE id = ?",
                (EpisodeState.RUNNING.value, time.time(), episode_id),
            )
        return int(self._db.execute("SELECT attempts FROM episodes WHERE id = ?", (episode_id,)).fetchone()[0])

    def update_info(self, episode_id: str, **fields: Any) -> None:
        allowed = {"map_name", "difficulty", "instruction", "stage", "step", "pose", "distance", "usage"}
        sets = {k: v for k, v in fields.items() if k in allowed}
        if not sets:
            return
        for k in ("pose", "usage"):
            if k in sets and sets[k] is not None and not isinstance(sets[k], str):
                sets[k] = json.dumps(sets[k])
        cols = ", ".join(f"{k} = ?" for k in sets)
        self._db.execute(f"UPDATE episodes SET {cols} WHERE id = ?", (*sets.values(), episode_id))

    def finish(
        self,
        episode_id: str,
        status: EpisodeState,
        *,
        metrics: EpisodeMetrics | None = None,
        error: str | None = None,
    ) -> None:
        self._db.execute(
            "UPDATE episodes SET status = ?, finished_at = ?, metrics = ?, error = ? WHERE id = ?",
            (status.value, time.time(), metrics.model_dump_json() if metrics else None, error, episode_id),
        )

    def status_of(self, episode_id: str) -> EpisodeState:
        row = self._db.execute("SELECT status FROM episodes WHERE id = ?", (episode_id,)).fetchone()
        if row is None:
            raise NotFound(f"episode {episode_id!r} not found")
        return EpisodeState(row["status"])

    # --- events -----------------------------------------------------------------------------

    def append_events(self, episode_id: str, events: Iterable[Event]) -> None:
        rows = [(episode_id, e.seq, e.kind, json.dumps(e.data)) for e in events]
        if rows:
            with self._db:
                self._db.execute("BEGIN")
                self._db.executemany("INSERT OR REPLACE INTO events VALUES (?, ?, ?, ?)", rows)

    def events(self, episode_id: str, *, after: int = -1, kinds: tuple[str, ...] | None = None) -> list[Event]:
        sql = "SELECT seq, kind, data FROM events WHERE episode_id = ? AND seq > ?"
        args: list[Any] = [episode_id, after]
        if kinds:
            sql += f" AND kind IN ({', '.join('?' for _ in kinds)})"
            args.extend(kinds)
        rows = self._db.execute(sql + " ORDER BY seq", args).fetchall()
        return [Event(r["seq"], r["kind"], json.loads(r["data"])) for r in rows]

    # --- rows → views -------------------------------------------------------------------------

    def _view(self, row: sqlite3.Row) -> EpisodeView:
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
