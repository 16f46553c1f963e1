"""One service's connection to its PostgreSQL database: reconnected when it broke, migrated on connect.

Memory's and the simulator's replicas keep their episode logs in a shared database behind the
leases of :mod:`shared.pglease`; both need the same plumbing: an autocommit connection shared by
the service's threads, versioned migrations applied once under an advisory lock (replicas starting
together migrate in turn), database errors translated to :class:`~shared.errors.Unavailable`, and
writes fenced by the episode's lease in one transaction.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import psycopg

from shared.errors import Unavailable
from shared.pglease import LeaseTable

T = TypeVar("T")
CONNECT_TIMEOUT_S = 3
#: ``(version, name, statements)`` of each migration, in order.
Migrations = Sequence[tuple[int, str, tuple[str, ...]]]


class Database:
    """``what`` names the service in errors; ``migrations_table`` records which migrations ran."""

    def __init__(self, dsn: str, what: str, migrations_table: str, migrations: Migrations, lock_key: int) -> None:
        self.dsn, self.what = dsn, what
        self._table, self._migrations, self._lock_key = migrations_table, migrations, lock_key
        self._lock = threading.RLock()
        self._conn: psycopg.Connection[Any] | None = None

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None

    def run(self, fn: Callable[[psycopg.Connection[Any]], T]) -> T:
        """``fn`` on the connection; a lost connection is closed (the next call reconnects) and reported."""
        with self._lock:
            conn = self._connection()
            try:
                return fn(conn)
            except psycopg.OperationalError as exc:
                conn.close()
                raise Unavailable(f"{self.what} database: {first_line(exc)}") from exc

    def fenced(self, leases: LeaseTable, episode_id: str, write: Callable[[psycopg.Connection[Any]], object]) -> None:
        """``write`` in one transaction, only while this replica holds the episode's lease."""

        def tx(conn: psycopg.Connection[Any]) -> None:
            with conn.transaction():
                leases.fence(conn, episode_id)
                write(conn)

        self.run(tx)

    def _connection(self) -> psycopg.Connection[Any]:
        if self._conn is not None and not self._conn.closed and not self._conn.broken:
            return self._conn
        try:
            conn = psycopg.connect(self.dsn, autocommit=True, connect_timeout=CONNECT_TIMEOUT_S)
        except psycopg.Error as exc:
            raise Unavailable(f"{self.what} database unreachable: {first_line(exc)}") from exc
        self._migrate(conn)
        self._conn = conn
        return conn

    def _migrate(self, conn: psycopg.Connection[Any]) -> None:
        conn.execute("SELECT pg_advisory_lock(%s)", (self._lock_key,))
        try:
            conn.execute(f"CREATE TABLE IF NOT EXISTS {self._table} (version INTEGER PRIMARY KEY, name TEXT NOT NULL)")
            done = {r[0] for r in conn.execute(f"SELECT version FROM {self._table}").fetchall()}
            for version, name, statements in self._migrations:
                if version in done:
                    continue
                with conn.transaction():
                    for statement in statements:
                        conn.execute(statement)
                    conn.execute(f"INSERT INTO {self._table} VALUES (%s, %s)", (version, name))
        finally:
            conn.execute("SELECT pg_advisory_unlock(%s)", (self._lock_key,))


def first_line(exc: BaseException) -> str:
    """A driver error's first line (psycopg's messages run on with context and hints)."""
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]
