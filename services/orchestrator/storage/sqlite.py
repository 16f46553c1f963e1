"""The episode store in one SQLite file (WAL): the embedded default for one orchestrator.

Calls are short and run on the event loop (WAL, ``synchronous=NORMAL``: a committed episode
survives a crash of the process; the last transactions may be lost only with the machine's power).
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from services.orchestrator.storage.migrations import Migration
from services.orchestrator.storage.sql import Row, SqlEpisodeStore
from shared.errors import Unavailable


class SqliteEpisodeStore(SqlEpisodeStore):
    now_sql = "((julianday('now') - 2440587.5) * 86400.0)"
    lock_sql = ""  # BEGIN IMMEDIATE takes the one writer lock: claims are serialised already

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
        self._db.row_factory = sqlite3.Row
        self._lock = threading.RLock()  # the API's sync routes run in threads; one transaction at a time
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute("PRAGMA busy_timeout=5000")
        self.migrate()

    def close(self) -> None:
        self._db.close()

    def _rows(self, sql: str, args: Sequence[Any] = ()) -> list[Row]:
        with self._lock, _translated():
            return list(self._db.execute(sql, args).fetchall())

    def _exec(self, sql: str, args: Sequence[Any] = ()) -> None:
        with self._lock, _translated():
            self._db.execute(sql, args)

    def _exec_many(self, sql: str, rows: Sequence[Sequence[Any]]) -> None:
        with self._lock, _translated():
            self._db.executemany(sql, rows)

    @contextmanager
    def _transaction(self) -> Iterator[None]:
        with self._lock:
            if self._db.in_transaction:  # nested: the outer one commits
                yield
                return
            with _translated():
                self._db.execute("BEGIN IMMEDIATE")
            try:
                yield
            except BaseException:
                self._db.rollback()
                raise
            with _translated():
                self._db.commit()

    @contextmanager
    def _migration_lock(self) -> Iterator[None]:
        with self._lock:
            yield

    def _statements(self, migration: Migration) -> tuple[str, ...]:
        return migration.sqlite

    def _is_unique_violation(self, exc: Exception) -> bool:
        return isinstance(exc, sqlite3.IntegrityError) and "UNIQUE" in str(exc)


@contextmanager
def _translated() -> Iterator[None]:
    """A locked or unreadable database file is the service's 503, not a 500 with a traceback."""
    try:
        yield
    except sqlite3.OperationalError as exc:
        raise Unavailable(f"episode database: {exc}") from exc
