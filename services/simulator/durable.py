"""A simulator episode's durable state, shared by simulator replicas: its create body and its actions.

An episode is deterministic given what created it and the actions applied since (GPS noise from
the episode's seed, frame noise per (seed, step)), so that is all a replica must log to let another
one take the episode over: re-create it from the body and re-apply the actions, rendering nothing
until the next frame is asked for. Tables ``sim_episodes`` and ``sim_actions`` in PostgreSQL, with
a lease per episode (``sim_leases``, :mod:`shared.pglease`): an episode is one replica's at a time,
and every write checks the lease in its own transaction, so a replica that lost an episode cannot
log a step after another took it over.

The action is logged before it is applied, in one short statement on the event loop (as the
orchestrator's store): a step whose log write fails changes nothing.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from typing import Any

import psycopg

from shared.errors import Conflict, Unavailable
from shared.pgconn import Database
from shared.pglease import LeaseTable, lease_table_sql

log = logging.getLogger("geonav.simulator.durable")

_MIGRATION_LOCK = 0x7369_6D75  # "simu"

#: Versioned: never edit a shipped entry, append one.
MIGRATIONS: tuple[tuple[int, str, tuple[str, ...]], ...] = (
    (
        1,
        "episodes, actions and leases",
        (
            "CREATE TABLE sim_episodes (episode_id TEXT PRIMARY KEY, create_json TEXT NOT NULL)",
            """CREATE TABLE sim_actions (
                episode_id TEXT NOT NULL REFERENCES sim_episodes(episode_id) ON DELETE CASCADE,
                step INTEGER NOT NULL, action TEXT NOT NULL, PRIMARY KEY (episode_id, step))""",
            lease_table_sql("sim_leases"),
        ),
    ),
)


class SimLog:
    """One replica's log and leases (``owner``, answering HTTP at ``url`` when it advertises one),
    with the leases it holds remembered locally."""

    def __init__(
        self,
        dsn: str,
        owner: str,
        lease_s: float,
        *,
        url: str | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.dsn, self.owner, self.lease_s, self._clock = dsn, owner, lease_s, clock
        self.leases = LeaseTable("sim_leases", owner, url, what="simulator")  # url: where the others forward to
        self.db = Database(dsn, "simulator", "sim_schema_migrations", MIGRATIONS, _MIGRATION_LOCK)
        self._held: dict[str, tuple[float, int]] = {}  # episode -> (local expiry, epoch)
        self.db.run(lambda conn: None)  # connect and migrate now: a replica without its database is not ready

    def close(self) -> None:
        self.db.close()

    # --- leases ----------------------------------------------------------------------------

    def acquire(self, episode_id: str) -> bool:
        """Own the episode (NotOwner when another replica does); True when it was not held without a
        break until now (an in-memory copy of it, if any, must be rebuilt from the log)."""
        if self.holds(episode_id):
            return False
        before = self._held.pop(episode_id, None)
        now = self._clock()
        epoch = self.db.run(lambda conn: self.leases.acquire(conn, episode_id, self.lease_s))
        self._held[episode_id] = (now + self.lease_s, epoch)
        return before is None or before[1] != epoch

    def holds(self, episode_id: str) -> bool:
        held = self._held.get(episode_id)
        return held is not None and self._clock() < held[0]

    def renew(self) -> list[str]:
        """Extend every held lease; the episodes lost meanwhile (taken over by another replica)."""
        ids = set(self._held)
        now = self._clock()
        still = set(self.db.run(lambda conn: self.leases.renew(conn, self.lease_s, ids)))
        for episode_id in still:
            self._held[episode_id] = (now + self.lease_s, self._held[episode_id][1])
        lost = sorted(ids - still)
        for episode_id in lost:
            self._held.pop(episode_id, None)
        return lost

    def release_all(self) -> None:
        """Hand every held episode back (a graceful stop): another replica takes it on at once."""
        for episode_id in sorted(self._held):
            self.db.run(lambda conn, e=episode_id: self.leases.release(conn, e))  # type: ignore[misc]
        self._held.clear()

    def forget(self, episode_id: str) -> None:
        self._held.pop(episode_id, None)

    # --- the log ---------------------------------------------------------------------------

    def begin(self, episode_id: str, create_json: str) -> None:
        """A new episode: own it and log what created it."""
        self.acquire(episode_id)
        try:
            self.db.fenced(
                self.leases,
                episode_id,
                lambda conn: conn.execute("INSERT INTO sim_episodes VALUES (%s, %s)", (episode_id, create_json)),
            )
        except psycopg.errors.UniqueViolation:
            raise Conflict(f"episode {episode_id} already exists") from None

    def append(self, episode_id: str, step: int, action: str) -> None:
        """The action that produces ``step``, logged before it is applied."""
        self.db.fenced(
            self.leases,
            episode_id,
            lambda conn: conn.execute("INSERT INTO sim_actions VALUES (%s, %s, %s)", (episode_id, step, action)),
        )

    def logged(self, episode_id: str) -> bool:
        """Whether the episode was ever created (and not deleted): an unknown one is refused before
        any lease is taken, so replicas asked about it together all say so, none stays silent."""
        return self.db.run(
            lambda conn: (
                conn.execute("SELECT 1 FROM sim_episodes WHERE episode_id = %s", (episode_id,)).fetchone() is not None
            )
        )

    def load(self, episode_id: str) -> tuple[str, list[str]] | None:
        """The create body and the actions in step order, or None for an episode never logged."""

        def read(conn: psycopg.Connection[Any]) -> tuple[str, list[str]] | None:
            row = conn.execute("SELECT create_json FROM sim_episodes WHERE episode_id = %s", (episode_id,)).fetchone()
            if row is None:
                return None
            acts = conn.execute(
                "SELECT action FROM sim_actions WHERE episode_id = %s ORDER BY step", (episode_id,)
            ).fetchall()
            return str(row[0]), [str(a[0]) for a in acts]

        return self.db.run(read)

    def delete(self, episode_id: str) -> None:
        def write(conn: psycopg.Connection[Any]) -> None:
            conn.execute("DELETE FROM sim_episodes WHERE episode_id = %s", (episode_id,))
            self.leases.release(conn, episode_id, anyone=True)

        self.db.fenced(self.leases, episode_id, write)
        self._held.pop(episode_id, None)


async def keep_leases(sim_log: SimLog, lost: Callable[[list[str]], None]) -> None:
    """Renew the held leases every third of their length until cancelled; report the ones lost."""
    while True:
        await asyncio.sleep(sim_log.lease_s / 3)
        try:
            gone = sim_log.renew()
        except Unavailable as exc:  # they lapse locally too: the next ask re-acquires (or is refused)
            log.warning("simulator leases not renewed: %s", exc.message)
            continue
        if gone:
            log.warning("no longer own %d episode(s) (taken over): %s", len(gone), gone)
            lost(gone)
