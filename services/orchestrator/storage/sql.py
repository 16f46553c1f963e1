"""The episode store's SQL, shared by SQLite and PostgreSQL.

Statements are written once, with ``?`` placeholders and the SQL both databases accept (``ON
CONFLICT … DO UPDATE``, ``RETURNING``); a dialect supplies the connection, the placeholder, the
database clock and the row-lock clause. Leases are read against the *database's* clock, so two
replicas whose own clocks disagree still agree on whether a lease has run out.

Claiming is one ``UPDATE … WHERE id IN (SELECT … FOR UPDATE SKIP LOCKED)`` on PostgreSQL: a row is
either locked by one claimer or skipped by the others, so two replicas can never both take an
episode (on SQLite the writer lock serialises claims the same way).
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections.abc import Collection, Iterable, Mapping, Sequence
from contextlib import AbstractContextManager
from typing import Any

from services.orchestrator.storage.base import ACTIVE, INFO_FIELDS, Event, body_hash, storable, view_of
from services.orchestrator.storage.migrations import MIGRATIONS, Migration
from shared.errors import Conflict, NotFound
from shared.schemas import EpisodeMetrics, EpisodeRequest, EpisodeState, EpisodeView

Row = Mapping[str, Any]

_INSERT = (
    "INSERT INTO episodes (id, request, status, agent, dataset_episode, map_name, instruction, created_at,"
    " idem_key, idem_hash) VALUES (?, ?, ?, ?, ?, ?, ?, {now}, ?, ?)"
)
_CLAIMABLE = "status IN (?, ?) AND (owner IS NULL OR lease_until < {now})"


class SqlEpisodeStore(ABC):
    """:class:`~services.orchestrator.storage.base.EpisodeStore` over a dialect's connection."""

    now_sql: str  # the database clock as seconds since the epoch
    lock_sql: str  # appended to the claim's inner SELECT

    # --- the dialect -----------------------------------------------------------------------

    @abstractmethod
    def _rows(self, sql: str, args: Sequence[Any] = ()) -> list[Row]: ...

    @abstractmethod
    def _exec(self, sql: str, args: Sequence[Any] = ()) -> None: ...

    @abstractmethod
    def _exec_many(self, sql: str, rows: Sequence[Sequence[Any]]) -> None: ...

    @abstractmethod
    def _transaction(self) -> AbstractContextManager[None]: ...

    @abstractmethod
    def _is_unique_violation(self, exc: Exception) -> bool: ...

    @abstractmethod
    def _migration_lock(self) -> AbstractContextManager[None]: ...

    @abstractmethod
    def _statements(self, migration: Migration) -> tuple[str, ...]: ...

    @abstractmethod
    def close(self) -> None: ...

    def _one(self, sql: str, args: Sequence[Any] = ()) -> Row | None:
        rows = self._rows(sql, args)
        return rows[0] if rows else None

    # --- schema ----------------------------------------------------------------------------

    def migrate(self) -> int:
        """Apply the migrations this database lacks; the version it is at afterwards."""
        with self._migration_lock():
            self._exec("CREATE TABLE IF NOT EXISTS schema_migrations (version INTEGER PRIMARY KEY, name TEXT NOT NULL)")
            done = {int(r["version"]) for r in self._rows("SELECT version FROM schema_migrations")}
            for m in MIGRATIONS:
                if m.version in done:
                    continue
                with self._transaction():
                    for statement in self._statements(m):
                        self._exec(statement)
                    self._exec("INSERT INTO schema_migrations (version, name) VALUES (?, ?)", (m.version, m.name))
        return self.schema_version()

    def schema_version(self) -> int:
        row = self._one("SELECT MAX(version) AS v FROM schema_migrations")
        return int(row["v"]) if row and row["v"] is not None else 0

    # --- episodes --------------------------------------------------------------------------

    def find_idempotent(self, idem_key: str, request: EpisodeRequest) -> EpisodeView | None:
        """The episode accepted earlier under this key; a different body under the same key is a 409."""
        row = self._one("SELECT * FROM episodes WHERE idem_key = ?", (idem_key,))
        if row is None:
            return None
        if row["idem_hash"] != body_hash(request):
            raise Conflict("Idempotency-Key was already used with a different request body")
        return view_of(row)

    @staticmethod
    def storable(request: EpisodeRequest) -> str:
        return storable(request)

    def insert(self, episode_id: str, request: EpisodeRequest, *, idem_key: str | None) -> EpisodeView:
        """Insert a queued episode; committed when this returns (before the 202 goes out).

        Two replicas that get the same Idempotency-Key at once both pass :meth:`find_idempotent`;
        the unique key lets one insert win and the other answers with the winner's episode.
        """
        stored = storable(request)
        map_name = request.custom.map_name if request.custom else (request.dataset_episode or "").split(":")[0]
        args = (
            episode_id,
            stored,
            EpisodeState.QUEUED.value,
            request.agent.value,
            request.dataset_episode,
            map_name or None,
            request.custom.instruction if request.custom else None,
            idem_key,
            body_hash(request) if idem_key is not None else None,
        )
        try:
            self._exec(_INSERT.format(now=self.now_sql), args)
        except Exception as exc:
            earlier = self.find_idempotent(idem_key, request) if idem_key and self._is_unique_violation(exc) else None
            if earlier is None:
                raise
            return earlier
        return self.get(episode_id)

    def get(self, episode_id: str) -> EpisodeView:
        row = self._one("SELECT * FROM episodes WHERE id = ?", (episode_id,))
        if row is None:
            raise NotFound(f"episode {episode_id!r} not found")
        return view_of(row)

    def request_of(self, episode_id: str) -> EpisodeRequest:
        row = self._one("SELECT request FROM episodes WHERE id = ?", (episode_id,))
        if row is None:
            raise NotFound(f"episode {episode_id!r} not found")
        return EpisodeRequest.model_validate_json(row["request"])

    def page(
        self, *, status: EpisodeState | None, limit: int, cursor: int | None
    ) -> tuple[list[EpisodeView], int | None]:
        """Newest first; ``cursor`` is the ``seq`` to continue below."""
        sql, args = "SELECT * FROM episodes WHERE 1=1", list[Any]()
        if status is not None:
            sql, args = sql + " AND status = ?", [*args, status.value]
        if cursor is not None:
            sql, args = sql + " AND seq < ?", [*args, cursor]
        rows = self._rows(sql + " ORDER BY seq DESC LIMIT ?", [*args, limit + 1])
        more, rows = len(rows) > limit, rows[:limit]
        return [view_of(r) for r in rows], (int(rows[-1]["seq"]) if more and rows else None)

    def count_active(self) -> int:
        row = self._one("SELECT COUNT(*) AS n FROM episodes WHERE status IN (?, ?)", ACTIVE)
        return int(row["n"]) if row else 0

    def unfinished(self) -> list[str]:
        """Queued and interrupted episodes in acceptance order (restart recovery)."""
        return [r["id"] for r in self._rows("SELECT id FROM episodes WHERE status IN (?, ?) ORDER BY seq", ACTIVE)]

    def mark_running(self, episode_id: str) -> int:
        """Start (or restart) an attempt; events of an earlier attempt are discarded."""
        with self._transaction():
            self._exec("DELETE FROM events WHERE episode_id = ?", (episode_id,))
            row = self._one(
                f"UPDATE episodes SET status = ?, started_at = {self.now_sql}, attempts = attempts + 1, step = 0,"
                " stage = NULL, error = NULL WHERE id = ? RETURNING attempts",
                (EpisodeState.RUNNING.value, episode_id),
            )
        if row is None:
            raise NotFound(f"episode {episode_id!r} not found")
        return int(row["attempts"])

    def update_info(self, episode_id: str, *, owner: str | None = None, **fields: Any) -> None:
        """Refresh the live fields; with ``owner``, only while that owner holds the episode."""
        sets = {k: v for k, v in fields.items() if k in INFO_FIELDS}
        if not sets:
            return
        for k in ("pose", "usage"):
            if k in sets and sets[k] is not None and not isinstance(sets[k], str):
                sets[k] = json.dumps(sets[k])
        cols = ", ".join(f"{k} = ?" for k in sets)  # names from INFO_FIELDS only
        fence, args = ("", ()) if owner is None else (" AND owner = ?", (owner,))
        self._exec(f"UPDATE episodes SET {cols} WHERE id = ?{fence}", (*sets.values(), episode_id, *args))

    def finish(
        self,
        episode_id: str,
        status: EpisodeState,
        *,
        metrics: EpisodeMetrics | None = None,
        error: str | None = None,
        owner: str | None = None,
    ) -> bool:
        """Record the end; with ``owner``, only while that owner holds the episode (the fence that
        keeps a replica which lost its lease from overwriting the result of the one that took over).
        Whether the row was written. The owner stays on the row (the lease goes): its last events,
        flushed after this, pass the same fence, and an ended episode is never claimable anyway."""
        fence, args = ("", ()) if owner is None else (" AND owner = ?", (owner,))
        rows = self._rows(
            f"UPDATE episodes SET status = ?, finished_at = {self.now_sql}, metrics = ?, error = ?,"
            f" lease_until = NULL WHERE id = ?{fence} RETURNING id",
            (status.value, metrics.model_dump_json() if metrics else None, error, episode_id, *args),
        )
        return bool(rows)

    def status_of(self, episode_id: str) -> EpisodeState:
        row = self._one("SELECT status FROM episodes WHERE id = ?", (episode_id,))
        if row is None:
            raise NotFound(f"episode {episode_id!r} not found")
        return EpisodeState(row["status"])

    # --- ownership -------------------------------------------------------------------------

    def claim(self, owner: str, *, lease_s: float, limit: int) -> list[str]:
        """Take up to ``limit`` active episodes nobody holds (or whose lease ran out), oldest first.

        Only newly taken ones: what this owner already holds, :meth:`renew` lists (a replica that
        restarts under the same name renews first, to learn what it was running)."""
        inner = f"SELECT id FROM episodes WHERE {_CLAIMABLE.format(now=self.now_sql)} ORDER BY seq LIMIT ?"
        with self._transaction():
            rows = self._rows(
                f"UPDATE episodes SET owner = ?, lease_until = {self.now_sql} + ? WHERE id IN ({inner}{self.lock_sql})"
                " RETURNING id, seq",
                (owner, lease_s, *ACTIVE, limit),
            )
        return [r["id"] for r in sorted(rows, key=lambda r: int(r["seq"]))]

    def renew(self, owner: str, *, lease_s: float, only: Collection[str] | None = None) -> list[str]:
        """Extend this owner's leases (of ``only`` these episodes when given); the episodes it still
        holds (one missing was taken over).

        Ownership is the ``owner`` column, the lease only says when others may take it: a lease that
        ran out but that nobody claimed yet is still this owner's to renew. A running replica renews
        only what it runs (``only``): an episode it gave up without handing back (the store failed
        as its run ended) must lapse and be re-run, not stay renewed and never run."""
        if only is not None and not only:
            return []
        sql = f"UPDATE episodes SET lease_until = {self.now_sql} + ? WHERE owner = ? AND status IN (?, ?)"
        args: list[Any] = [lease_s, owner, *ACTIVE]
        if only is not None:
            ids = sorted(only)
            sql += f" AND id IN ({', '.join('?' for _ in ids)})"
            args.extend(ids)
        rows = self._rows(sql + " RETURNING id", args)
        return sorted(r["id"] for r in rows)

    def any_claimable(self) -> bool:
        """Whether :meth:`claim` would find anything: a plain read, so an idle replica's poll takes no
        writer lock (SQLite has one for the whole file; every UPDATE, even one that matches no row,
        takes it, and the API's inserts and the runs' event appends queued behind each poll)."""
        return (
            self._one(f"SELECT 1 AS one FROM episodes WHERE {_CLAIMABLE.format(now=self.now_sql)} LIMIT 1", ACTIVE)
            is not None
        )

    def release(self, owner: str, episode_id: str) -> None:
        """Give an active episode back (another replica may claim it at once); an ended one keeps its
        owner, the fence its last event flush passed."""
        self._exec(
            "UPDATE episodes SET owner = NULL, lease_until = NULL WHERE id = ? AND owner = ? AND status IN (?, ?)",
            (episode_id, owner, *ACTIVE),
        )

    # --- events ----------------------------------------------------------------------------

    def append_events(self, episode_id: str, events: Iterable[Event], *, owner: str | None = None) -> None:
        """Store events (a rewritten seq replaces its row); with ``owner``, only while that owner
        holds the episode, so a replica that lost its lease cannot overwrite the new run's events."""
        rows: list[tuple[Any, ...]] = [(episode_id, e.seq, e.kind, json.dumps(e.data)) for e in events]
        if not rows:
            return
        upsert = " ON CONFLICT (episode_id, seq) DO UPDATE SET kind = excluded.kind, data = excluded.data"
        if owner is None:
            sql = "INSERT INTO events (episode_id, seq, kind, data) VALUES (?, ?, ?, ?)" + upsert
        else:
            sql = (
                "INSERT INTO events (episode_id, seq, kind, data) SELECT ?, ?, ?, ?"
                " WHERE EXISTS (SELECT 1 FROM episodes WHERE id = ? AND owner = ?)" + upsert
            )
            rows = [(*r, episode_id, owner) for r in rows]
        with self._transaction():
            self._exec_many(sql, rows)

    def events(self, episode_id: str, *, after: int = -1, kinds: tuple[str, ...] | None = None) -> list[Event]:
        sql = "SELECT seq, kind, data FROM events WHERE episode_id = ? AND seq > ?"
        args: list[Any] = [episode_id, after]
        if kinds:
            sql += f" AND kind IN ({', '.join('?' for _ in kinds)})"
            args.extend(kinds)
        rows = self._rows(sql + " ORDER BY seq", args)
        return [Event(int(r["seq"]), r["kind"], json.loads(r["data"])) for r in rows]
