"""Durable state of the memory service: SQLite in WAL mode under the data directory.

Tables: ``episodes`` (the init body and its hash), ``batches`` (every accepted DetectionBatch,
append-only, keyed (episode, step): the log) and ``snapshots`` (the latest state per episode, written
after the batch it follows). A batch is committed before its ack is published, so an acknowledged
step survives ``kill -9``; recovery is the snapshot plus the batches after it.

Durability is ``synchronous=NORMAL`` by default (``GEONAV_MEMORY_SQLITE_SYNCHRONOUS``). In WAL mode a
NORMAL commit is a write into the OS page cache, which outlives the process: ``kill -9`` of memory
(promise 3 of docs/reliability.md, its fault tests) loses nothing. What it gives up is power loss
or a kernel crash of memory's host, which may roll back the last commits (the database stays
consistent; the WAL is fsynced at each checkpoint). FULL fsyncs every commit, and that fsync sat on
every step's critical path between the detections and the ack: measured on the shared 2-core machine
(2026-12-21, load 10–12, 363 appends of real 30–40 kB batches interleaved), FULL 3.75 ms median /
19.3 ms p99 per append against NORMAL 0.20 ms / 19.9 ms (the p99 of both is the page cache under the
machine's load); the stack run before measured FULL at 0.5–1.1 ms median, 8.5 ms p99. The power loss
NORMAL does not cover costs no wrong result: when the whole host goes down the orchestrator re-runs
the interrupted episodes from the start with a new run token (memory's lost tail is discarded with
the old episode), and when only memory's host does, the orchestrator's republished step waits in the
future-step buffer for the lost steps and the episode fails at that step after its retries, never
with a different graph. A deployment that would rather pay the fsync sets FULL.

All calls run on one dedicated thread (:class:`AsyncStore`): SQLite connections are not shared
across threads, and the event loop never waits on an fsync.
"""

from __future__ import annotations

import asyncio
import logging
import sqlite3
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TypeVar

from shared.errors import Unavailable

log = logging.getLogger("geonav.memory.store")

T = TypeVar("T")

SCHEMA_VERSION = 1
SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS episodes (
    episode_id TEXT PRIMARY KEY,
    init_json  BLOB NOT NULL,
    init_hash  TEXT NOT NULL,
    created_ns INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS batches (
    episode_id TEXT NOT NULL REFERENCES episodes(episode_id) ON DELETE CASCADE,
    step       INTEGER NOT NULL,
    batch_json BLOB NOT NULL,
    PRIMARY KEY (episode_id, step)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS snapshots (
    episode_id TEXT PRIMARY KEY REFERENCES episodes(episode_id) ON DELETE CASCADE,
    step       INTEGER NOT NULL,
    state      BLOB NOT NULL
);
"""


@dataclass(frozen=True)
class StoredEpisode:
    episode_id: str
    init_json: bytes
    init_hash: str
    snapshot_step: int | None
    snapshot: bytes | None


class LogStore(Protocol):
    """What the manager needs of a durable log: :class:`Store` (one replica) or
    :class:`~services.memory.pgstore.PgStore` (shared by replicas, every write fenced by a lease)."""

    def close(self) -> None: ...

    def put_episode(self, episode_id: str, init_json: bytes, init_hash: str, created_ns: int) -> None: ...

    def delete_episode(self, episode_id: str) -> None: ...

    def append_batch(self, episode_id: str, step: int, batch_json: bytes, snapshot: bytes | None = None) -> None: ...

    def put_snapshot(self, episode_id: str, step: int, snapshot: bytes) -> None: ...

    def replace_batch(self, episode_id: str, step: int, batch_json: bytes) -> None: ...

    def episodes(self) -> list[StoredEpisode]: ...

    def episode_index(self) -> dict[str, str]: ...

    def episode(self, episode_id: str) -> StoredEpisode | None: ...

    def batches(self, episode_id: str, after_step: int | None = None) -> Iterator[bytes]: ...


class Store:
    """Synchronous SQLite access (use from one thread)."""

    shared = False  # this replica's own file: no other replica writes it

    def __init__(self, path: Path, synchronous: str = "NORMAL") -> None:
        self.path = path
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute(f"PRAGMA synchronous={'FULL' if synchronous == 'FULL' else 'NORMAL'}")
            self._db.execute("PRAGMA foreign_keys=ON")
            self._db.executescript(SCHEMA)
            self._check_version()
        except (sqlite3.Error, OSError) as exc:
            raise Unavailable(f"memory store {path}: {exc}") from exc

    def _check_version(self) -> None:
        row = self._db.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        if row is None:
            self._db.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        elif int(row[0]) != SCHEMA_VERSION:
            raise Unavailable(f"memory store {self.path} has schema version {row[0]}, expected {SCHEMA_VERSION}")

    def close(self) -> None:
        self._db.close()

    def _tx(self, fn: Callable[[sqlite3.Connection], T]) -> T:
        try:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                out = fn(self._db)
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
            return out
        except sqlite3.Error as exc:
            raise Unavailable(f"memory store {self.path}: {exc}") from exc

    # --- writes ----------------------------------------------------------------------------

    def put_episode(self, episode_id: str, init_json: bytes, init_hash: str, created_ns: int) -> None:
        self._tx(
            lambda db: db.execute(
                "INSERT INTO episodes VALUES (?, ?, ?, ?)", (episode_id, init_json, init_hash, created_ns)
            )
        )

    def delete_episode(self, episode_id: str) -> None:
        self._tx(lambda db: db.execute("DELETE FROM episodes WHERE episode_id=?", (episode_id,)))

    def append_batch(self, episode_id: str, step: int, batch_json: bytes, snapshot: bytes | None = None) -> None:
        """The batch and (optionally) the snapshot taken after it, in one transaction."""

        def write(db: sqlite3.Connection) -> None:
            db.execute("INSERT INTO batches VALUES (?, ?, ?)", (episode_id, step, batch_json))
            if snapshot is not None:
                db.execute("INSERT OR REPLACE INTO snapshots VALUES (?, ?, ?)", (episode_id, step, snapshot))

        self._tx(write)

    def put_snapshot(self, episode_id: str, step: int, snapshot: bytes) -> None:
        """The state after ``step`` (its batch is already stored): recovery replays only what follows."""
        self._tx(
            lambda db: db.execute("INSERT OR REPLACE INTO snapshots VALUES (?, ?, ?)", (episode_id, step, snapshot))
        )

    def replace_batch(self, episode_id: str, step: int, batch_json: bytes) -> None:
        """Overwrite a stored batch (one the graph could not take is kept as what was applied)."""
        self._tx(
            lambda db: db.execute(
                "UPDATE batches SET batch_json=? WHERE episode_id=? AND step=?", (batch_json, episode_id, step)
            )
        )

    # --- reads -----------------------------------------------------------------------------

    def episodes(self) -> list[StoredEpisode]:
        try:
            rows = self._db.execute(
                "SELECT e.episode_id, e.init_json, e.init_hash, s.step, s.state FROM episodes e "
                "LEFT JOIN snapshots s ON s.episode_id = e.episode_id ORDER BY e.created_ns, e.episode_id"
            ).fetchall()
        except sqlite3.Error as exc:
            raise Unavailable(f"memory store {self.path}: {exc}") from exc
        return [StoredEpisode(r[0], bytes(r[1]), r[2], r[3], None if r[4] is None else bytes(r[4])) for r in rows]

    def episode_index(self) -> dict[str, str]:
        """Every stored episode id with its init hash (cheap: no snapshot is read)."""
        try:
            rows = self._db.execute("SELECT episode_id, init_hash FROM episodes").fetchall()
        except sqlite3.Error as exc:
            raise Unavailable(f"memory store {self.path}: {exc}") from exc
        return {str(r[0]): str(r[1]) for r in rows}

    def episode(self, episode_id: str) -> StoredEpisode | None:
        """One stored episode with its latest snapshot, or None."""
        try:
            r = self._db.execute(
                "SELECT e.episode_id, e.init_json, e.init_hash, s.step, s.state FROM episodes e "
                "LEFT JOIN snapshots s ON s.episode_id = e.episode_id WHERE e.episode_id = ?",
                (episode_id,),
            ).fetchone()
        except sqlite3.Error as exc:
            raise Unavailable(f"memory store {self.path}: {exc}") from exc
        if r is None:
            return None
        return StoredEpisode(r[0], bytes(r[1]), r[2], r[3], None if r[4] is None else bytes(r[4]))

    def batches(self, episode_id: str, after_step: int | None = None) -> Iterator[bytes]:
        """The stored batches in step order (those after ``after_step`` when given)."""
        lo = -1 if after_step is None else after_step
        try:
            cur = self._db.execute(
                "SELECT batch_json FROM batches WHERE episode_id=? AND step>? ORDER BY step", (episode_id, lo)
            )
            for (blob,) in cur:
                yield bytes(blob)
        except sqlite3.Error as exc:
            raise Unavailable(f"memory store {self.path}: {exc}") from exc


class AsyncStore:
    """The store on its own thread; every call is awaited from the loop."""

    def __init__(self, store: LogStore, pool: ThreadPoolExecutor) -> None:
        self.store = store
        self._pool = pool

    @classmethod
    async def open(cls, path: Path, synchronous: str = "NORMAL") -> AsyncStore:
        return await cls.open_with(lambda: Store(path, synchronous))

    @classmethod
    async def open_with(cls, make: Callable[[], LogStore]) -> AsyncStore:
        """The store ``make`` opens, opened (and from then on used) on the store thread."""
        pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="memory-store")
        try:
            store = await asyncio.get_running_loop().run_in_executor(pool, make)
        except BaseException:
            pool.shutdown(wait=False)
            raise
        return cls(store, pool)

    async def run(self, fn: Callable[..., T], *args: object) -> T:
        return await asyncio.get_running_loop().run_in_executor(self._pool, fn, *args)

    def run_blocking(self, fn: Callable[..., T], *args: object) -> T:
        """The same call, waited for synchronously (still on the store thread)."""
        return self._pool.submit(fn, *args).result()

    async def close(self) -> None:
        await self.run(self.store.close)
        self._pool.shutdown(wait=True)
