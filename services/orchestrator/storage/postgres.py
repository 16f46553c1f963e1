"""The episode store in PostgreSQL (psycopg 3): shared by orchestrator replicas.

One connection per store, reopened on the next call after the server went away: while the
database is down every call raises :class:`~shared.errors.Unavailable` (the API's 503 with the
reason) instead of accepting what it could not persist, and work resumes when the server is back
without a restart of the service. The schema is migrated on the first successful connection, under
an advisory lock so replicas starting together take turns.

Calls are short and synchronous, as with SQLite: a loopback round trip is a fraction of a
millisecond; a remote database would want an async driver and a pool (left for the scale-out).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import psycopg
from psycopg.rows import dict_row

from services.orchestrator.storage.migrations import Migration
from services.orchestrator.storage.sql import Row, SqlEpisodeStore
from shared.errors import Unavailable

_MIGRATION_LOCK = 0x6765_6F6E  # "geon": the advisory lock key replicas migrate under
CONNECT_TIMEOUT_S = 3


def redacted(dsn: str) -> str:
    """The DSN without its password, for messages and logs."""
    info = psycopg.conninfo.conninfo_to_dict(dsn)
    info.pop("password", None)
    return psycopg.conninfo.make_conninfo("", **{k: v for k, v in info.items() if v is not None})


class PostgresEpisodeStore(SqlEpisodeStore):
    now_sql = "extract(epoch from clock_timestamp())::double precision"
    lock_sql = " FOR UPDATE SKIP LOCKED"

    def __init__(self, dsn: str) -> None:
        self.dsn = dsn
        self._lock = threading.RLock()
        self._conn: psycopg.Connection[dict[str, Any]] | None = None
        self._migrated = False
        try:
            self._connection()
        except Unavailable:
            pass  # not up yet: every call says so until it is, then migrates

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None

    def _connection(self) -> psycopg.Connection[dict[str, Any]]:
        with self._lock:
            if self._conn is not None and not self._conn.closed and not self._conn.broken:
                return self._conn
            try:
                self._conn = psycopg.connect(
                    self.dsn, autocommit=True, row_factory=dict_row, connect_timeout=CONNECT_TIMEOUT_S
                )
            except psycopg.Error as exc:
                raise Unavailable(f"episode database {redacted(self.dsn)} unreachable: {_first_line(exc)}") from exc
            if not self._migrated:
                self.migrate()
                self._migrated = True
            return self._conn

    @contextmanager
    def _translated(self) -> Iterator[psycopg.Connection[dict[str, Any]]]:
        with self._lock:
            conn = self._connection()
            try:
                yield conn
            except psycopg.OperationalError as exc:
                conn.close()
                raise Unavailable(f"episode database: {_first_line(exc)}") from exc

    def _rows(self, sql: str, args: Sequence[Any] = ()) -> list[Row]:
        with self._translated() as conn:
            cur = conn.execute(_placeholders(sql), args)
            return list(cur.fetchall()) if cur.description else []

    def _exec(self, sql: str, args: Sequence[Any] = ()) -> None:
        with self._translated() as conn:
            conn.execute(_placeholders(sql), args)

    def _exec_many(self, sql: str, rows: Sequence[Sequence[Any]]) -> None:
        with self._translated() as conn, conn.cursor() as cur:
            cur.executemany(_placeholders(sql), rows)

    @contextmanager
    def _transaction(self) -> Iterator[None]:
        with self._translated() as conn, conn.transaction():
            yield

    @contextmanager
    def _migration_lock(self) -> Iterator[None]:
        with self._translated() as conn:
            conn.execute("SELECT pg_advisory_lock(%s)", (_MIGRATION_LOCK,))
            try:
                yield
            finally:
                if not conn.closed:
                    conn.execute("SELECT pg_advisory_unlock(%s)", (_MIGRATION_LOCK,))

    def _statements(self, migration: Migration) -> tuple[str, ...]:
        return migration.postgres

    def _is_unique_violation(self, exc: Exception) -> bool:
        return isinstance(exc, psycopg.errors.UniqueViolation)


def _placeholders(sql: str) -> str:
    """The store's ``?`` placeholders as psycopg's ``%s`` (the store's SQL has no other ? or %)."""
    return sql.replace("?", "%s")


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]
