"""Episode leases in a PostgreSQL table: one replica of a service owns an episode at a time.

Memory and the simulator keep their durable state per episode in a database their replicas share;
this is the lease both put in front of it. A lease row (``episode_id, owner, lease_until, epoch,
owner_url``) says which replica owns the episode and until when without renewing, on the
database's clock. :meth:`LeaseTable.fence` takes the row ``FOR SHARE`` inside the transaction of a
write and refuses the write unless this replica owns it; a takeover updates the row, so it waits
for a write in flight to commit and then sees it. The epoch grows each time the episode changes
hands: a replica whose lease lapsed and that gets it back with another epoch knows another replica
wrote meanwhile and that its copy is stale. A released lease keeps its row (lapsed), so the epoch
never restarts.

The table is each service's own (its migrations create it); the functions take a psycopg
connection and run one statement or take part in the caller's transaction.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import TYPE_CHECKING, Any

from shared.errors import Conflict

if TYPE_CHECKING:  # NotOwner is imported where no database is configured: psycopg only for types
    import psycopg

NOW = "extract(epoch from clock_timestamp())::double precision"


def lease_table_sql(table: str) -> str:
    """The ``CREATE TABLE`` of a lease table (for a service's first migration)."""
    return (
        f"CREATE TABLE {table} (episode_id TEXT PRIMARY KEY, owner TEXT NOT NULL,"
        " lease_until DOUBLE PRECISION NOT NULL, epoch BIGINT NOT NULL DEFAULT 0, owner_url TEXT)"
    )


class NotOwner(Conflict):
    """Another replica owns the episode (``details``: its name, how long its lease still runs and,
    when it advertises one, the URL its HTTP API answers at)."""

    def __init__(self, episode_id: str, owner: str, left_s: float, url: str | None = None, *, what: str = "") -> None:
        replica = f"{what} replica" if what else "replica"
        super().__init__(
            f"episode {episode_id!r} is owned by {replica} {owner!r} (lease for another {max(0.0, left_s):.1f} s)",
            details={"owner": owner, "retry_after_s": max(0.0, left_s), "owner_url": url},
        )
        self.owner, self.left_s, self.url = owner, left_s, url


class LeaseTable:
    """One replica's view of a lease table: ``owner`` is its name, ``url`` where it answers."""

    def __init__(self, table: str, owner: str, url: str | None = None, *, what: str = "") -> None:
        self.table, self.owner, self.url, self.what = table, owner, url, what

    def acquire(self, conn: psycopg.Connection[Any], episode_id: str, lease_s: float) -> int:
        """Own the episode for ``lease_s`` (renewing it if owned already), or NotOwner while another
        replica's lease runs; the lease's epoch. One upsert: of two replicas that find a lease
        lapsed, the row lock lets one take it and shows the other the winner."""
        t = self.table
        won = conn.execute(
            f"INSERT INTO {t} (episode_id, owner, lease_until, epoch, owner_url) VALUES (%s, %s, {NOW} + %s, 0, %s)"
            " ON CONFLICT (episode_id) DO UPDATE SET owner = excluded.owner, lease_until = excluded.lease_until,"
            f" owner_url = excluded.owner_url,"
            f" epoch = {t}.epoch + CASE WHEN {t}.owner = excluded.owner THEN 0 ELSE 1 END"
            f" WHERE {t}.owner = excluded.owner OR {t}.lease_until < {NOW} RETURNING epoch",
            (episode_id, self.owner, lease_s, self.url),
        ).fetchone()
        if won is not None:
            return int(won[0])
        raise self._refusal(
            episode_id,
            conn.execute(
                f"SELECT owner, lease_until - {NOW}, owner_url FROM {t} WHERE episode_id = %s", (episode_id,)
            ).fetchone(),
        )

    def fence(self, conn: psycopg.Connection[Any], episode_id: str) -> None:
        """(inside the write's transaction) NotOwner unless this replica owns the episode."""
        row = conn.execute(
            f"SELECT owner, lease_until - {NOW}, owner_url FROM {self.table} WHERE episode_id = %s FOR SHARE",
            (episode_id,),
        ).fetchone()
        if row is None or row[0] != self.owner:
            raise self._refusal(episode_id, row)

    def renew(self, conn: psycopg.Connection[Any], lease_s: float, episode_ids: Collection[str]) -> list[str]:
        """Extend these leases; the ones this replica still owns (a missing one was taken over)."""
        if not episode_ids:
            return []
        rows = conn.execute(
            f"UPDATE {self.table} SET lease_until = {NOW} + %s WHERE owner = %s AND episode_id = ANY(%s)"
            " RETURNING episode_id",
            (lease_s, self.owner, sorted(episode_ids)),
        ).fetchall()
        return sorted(r[0] for r in rows)

    def release(self, conn: psycopg.Connection[Any], episode_id: str, *, anyone: bool = False) -> None:
        """Let another replica take the episode at once (the row stays, lapsed). ``anyone``: whoever
        holds it (the episode was deleted under this replica's fence)."""
        sql = f"UPDATE {self.table} SET lease_until = 0 WHERE episode_id = %s"
        conn.execute(sql if anyone else sql + " AND owner = %s", (episode_id,) if anyone else (episode_id, self.owner))

    def _refusal(self, episode_id: str, row: tuple[Any, ...] | None) -> NotOwner:
        if row is None:
            return NotOwner(episode_id, "(nobody)", 0.0, what=self.what)
        return NotOwner(episode_id, str(row[0]), float(row[1]), row[2], what=self.what)
