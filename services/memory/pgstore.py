"""Memory's durable log in PostgreSQL, shared by memory replicas, with the episode leases.

The same log as :class:`~services.memory.store.Store` (the init body, every accepted batch keyed
(episode, step), the latest snapshot), so a replica that takes an episode over rebuilds it exactly
as a restarted single replica does: snapshot + the batches after it. What sharing adds is the
lease (``memory_leases``: which replica owns an episode, until when without renewing) and the fence:
every write of an episode first takes its lease row ``FOR SHARE`` and checks that this store's
owner holds it. A takeover updates that row, so it waits for a write in flight to commit and then
reads it, and a replica that lost the lease (paused past it, cut off) can never log a step after
the new owner rebuilt the episode: two replicas never both extend one log (split brain is refused
by the database, not avoided by timing).

Calls are synchronous on memory's one store thread (:class:`~services.memory.store.AsyncStore`),
one connection, reopened on the next call after the server went away; every failure to reach it
is :class:`~shared.errors.Unavailable`.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from typing import Any

import psycopg

from services.memory.store import StoredEpisode
from shared.pgconn import Database
from shared.pglease import LeaseTable

_MIGRATION_LOCK = 0x6D65_6D6F  # "memo": replicas starting together migrate in turn

#: Versioned like the orchestrator's store: never edit a shipped entry, append one.
MIGRATIONS: tuple[tuple[int, str, tuple[str, ...]], ...] = (
    (
        1,
        "episodes, batches, snapshots and leases",
        (
            """CREATE TABLE memory_episodes (episode_id TEXT PRIMARY KEY, init_json BYTEA NOT NULL,
                init_hash TEXT NOT NULL, created_ns BIGINT NOT NULL)""",
            """CREATE TABLE memory_batches (
                episode_id TEXT NOT NULL REFERENCES memory_episodes(episode_id) ON DELETE CASCADE,
                step INTEGER NOT NULL, batch_json BYTEA NOT NULL, PRIMARY KEY (episode_id, step))""",
            """CREATE TABLE memory_snapshots (
                episode_id TEXT PRIMARY KEY REFERENCES memory_episodes(episode_id) ON DELETE CASCADE,
                step INTEGER NOT NULL, state BYTEA NOT NULL)""",
            """CREATE TABLE memory_leases (episode_id TEXT PRIMARY KEY, owner TEXT NOT NULL,
                lease_until DOUBLE PRECISION NOT NULL, epoch BIGINT NOT NULL DEFAULT 0)""",
        ),
    ),
    (2, "where each owner answers HTTP", ("ALTER TABLE memory_leases ADD COLUMN owner_url TEXT",)),
)


class PgStore:
    """The log and the leases of one replica (``owner``) on a shared database."""

    shared = True

    def __init__(self, dsn: str, owner: str, url: str | None = None) -> None:
        self.dsn, self.owner, self.url = dsn, owner, url
        self.leases = LeaseTable("memory_leases", owner, url, what="memory")
        self.db = Database(dsn, "memory", "memory_schema_migrations", MIGRATIONS, _MIGRATION_LOCK)
        self.db.run(lambda conn: None)  # connect and migrate now

    def close(self) -> None:
        self.db.close()

    # --- leases ----------------------------------------------------------------------------

    def acquire(self, episode_id: str, lease_s: float) -> int:
        """Own the episode (:meth:`shared.pglease.LeaseTable.acquire`); its lease's epoch."""
        return self.db.run(lambda conn: self.leases.acquire(conn, episode_id, lease_s))

    def renew(self, lease_s: float, episode_ids: Collection[str]) -> list[str]:
        """Extend these leases; the ones this owner still holds (a missing one was taken over)."""
        return self.db.run(lambda conn: self.leases.renew(conn, lease_s, episode_ids))

    def release(self, episode_id: str) -> None:
        """Give the episode up (a graceful stop): another replica may take it at once."""
        self.db.run(lambda conn: self.leases.release(conn, episode_id))

    # --- writes (fenced) -------------------------------------------------------------------

    def put_episode(self, episode_id: str, init_json: bytes, init_hash: str, created_ns: int) -> None:
        self.db.fenced(
            self.leases,
            episode_id,
            lambda conn: conn.execute(
                "INSERT INTO memory_episodes VALUES (%s, %s, %s, %s)", (episode_id, init_json, init_hash, created_ns)
            ),
        )

    def delete_episode(self, episode_id: str) -> None:
        def write(conn: psycopg.Connection[Any]) -> None:
            conn.execute("DELETE FROM memory_episodes WHERE episode_id = %s", (episode_id,))
            self.leases.release(conn, episode_id, anyone=True)

        self.db.fenced(self.leases, episode_id, write)

    def append_batch(self, episode_id: str, step: int, batch_json: bytes, snapshot: bytes | None = None) -> None:
        def write(conn: psycopg.Connection[Any]) -> None:
            conn.execute("INSERT INTO memory_batches VALUES (%s, %s, %s)", (episode_id, step, batch_json))
            if snapshot is not None:
                _put_snapshot(conn, episode_id, step, snapshot)

        self.db.fenced(self.leases, episode_id, write)

    def put_snapshot(self, episode_id: str, step: int, snapshot: bytes) -> None:
        self.db.fenced(self.leases, episode_id, lambda conn: _put_snapshot(conn, episode_id, step, snapshot))

    def replace_batch(self, episode_id: str, step: int, batch_json: bytes) -> None:
        self.db.fenced(
            self.leases,
            episode_id,
            lambda conn: conn.execute(
                "UPDATE memory_batches SET batch_json = %s WHERE episode_id = %s AND step = %s",
                (batch_json, episode_id, step),
            ),
        )

    # --- reads -----------------------------------------------------------------------------

    def episodes(self) -> list[StoredEpisode]:
        rows = self.db.run(lambda conn: conn.execute(_SELECT + " ORDER BY e.created_ns, e.episode_id").fetchall())
        return [_stored(r) for r in rows]

    def episode_index(self) -> dict[str, str]:
        rows = self.db.run(lambda conn: conn.execute("SELECT episode_id, init_hash FROM memory_episodes").fetchall())
        return {str(r[0]): str(r[1]) for r in rows}

    def episode(self, episode_id: str) -> StoredEpisode | None:
        row = self.db.run(lambda conn: conn.execute(_SELECT + " WHERE e.episode_id = %s", (episode_id,)).fetchone())
        return None if row is None else _stored(row)

    def batches(self, episode_id: str, after_step: int | None = None) -> Iterator[bytes]:
        lo = -1 if after_step is None else after_step
        rows = self.db.run(
            lambda conn: conn.execute(
                "SELECT batch_json FROM memory_batches WHERE episode_id = %s AND step > %s ORDER BY step",
                (episode_id, lo),
            ).fetchall()
        )
        for (blob,) in rows:
            yield bytes(blob)


_SELECT = (
    "SELECT e.episode_id, e.init_json, e.init_hash, s.step, s.state FROM memory_episodes e"
    " LEFT JOIN memory_snapshots s ON s.episode_id = e.episode_id"
)


def _put_snapshot(conn: psycopg.Connection[Any], episode_id: str, step: int, snapshot: bytes) -> None:
    conn.execute(
        "INSERT INTO memory_snapshots VALUES (%s, %s, %s) ON CONFLICT (episode_id)"
        " DO UPDATE SET step = excluded.step, state = excluded.state",
        (episode_id, step, snapshot),
    )


def _stored(r: tuple[Any, ...]) -> StoredEpisode:
    return StoredEpisode(r[0], bytes(r[1]), r[2], r[3], None if r[4] is None else bytes(r[4]))
