"""Which episodes this memory replica serves: all of them alone, or those it holds a lease on.

One replica (the SQLite default, ``make run``) owns every episode (:class:`SoleOwner`). Several
replicas on one PostgreSQL database (``GEONAV_MEMORY_DATABASE_URL``) each serve the episodes they
hold a lease on (:class:`Leases`): an episode is taken on first use (its create, a batch, a read),
renewed every third of ``lease_s`` while held, and given up on a graceful stop. Detections reach
every replica on the bus; the ones that do not own the episode drop them, counted, unlogged. When
an owner dies its lease lapses and the first replica that is asked for the episode after that takes
it and rebuilds it from the shared log (snapshot + replay, as a restart does); the database fences
every write (:mod:`services.memory.pgstore`), so a replica that lost an episode cannot extend its log.

Why leases in the database and not consistent hashing over Zenoh liveliness: the log is in the
database already, and a lease there is checked in the same transaction as the write it guards;
membership seen through liveliness can disagree between two replicas for a moment, and the write
would still need the database's fence.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

from services.memory.store import AsyncStore
from shared.errors import Unavailable
from shared.pglease import NotOwner

if TYPE_CHECKING:  # psycopg is imported only by a replica configured with a database
    from services.memory.pgstore import PgStore

log = logging.getLogger("geonav.memory.ownership")

__all__ = ["Leases", "NotOwner", "Ownership", "SoleOwner"]


class Ownership(Protocol):
    #: Other replicas write the same log: an episode this one has not seen may exist, and one it
    #: holds may be taken from it.
    shared: bool

    async def acquire(self, episode_id: str) -> bool:
        """Own the episode (NotOwner when another replica does); True when it was not held without a
        break until now (what is in memory of it, if anything, must be rebuilt from the log)."""
        ...

    def holds(self, episode_id: str) -> bool: ...

    def forget(self, episode_id: str) -> None: ...

    def start(self, lost: Callable[[list[str]], None]) -> None: ...

    async def stop(self) -> None:
        """Stop renewing and hand every held episode back."""
        ...


class SoleOwner:
    """The only replica: it owns every episode, nothing to take or renew."""

    shared = False

    async def acquire(self, episode_id: str) -> bool:
        return False

    def holds(self, episode_id: str) -> bool:
        return True

    def forget(self, episode_id: str) -> None:
        return None

    def start(self, lost: Callable[[list[str]], None]) -> None:
        return None

    async def stop(self) -> None:
        return None


class Leases:
    """Leases in the shared database, remembered locally so that a held episode costs no query
    per batch and one known to be another replica's none either until its lease could have lapsed."""

    shared = True

    def __init__(self, store: AsyncStore, pg: PgStore, lease_s: float) -> None:
        self.store, self.pg, self.lease_s = store, pg, lease_s
        self._held: dict[str, tuple[float, int]] = {}  # episode -> (local expiry, epoch)
        self._others: dict[str, tuple[float, NotOwner]] = {}  # episode -> (local expiry, the refusal)
        self._task: asyncio.Task[None] | None = None

    def _now(self) -> float:
        return asyncio.get_running_loop().time()

    async def acquire(self, episode_id: str) -> bool:
        now = self._now()
        if self.holds(episode_id):
            return False
        known = self._others.get(episode_id)
        if known is not None and now < known[0]:
            raise known[1]
        before = self._held.pop(episode_id, None)
        try:
            epoch = await self.store.run(self.pg.acquire, episode_id, self.lease_s)
        except NotOwner as exc:
            self._others[episode_id] = (now + exc.left_s, exc)
            raise
        self._others.pop(episode_id, None)
        self._held[episode_id] = (now + self.lease_s, epoch)
        return before is None or before[1] != epoch

    def holds(self, episode_id: str) -> bool:
        held = self._held.get(episode_id)
        return held is not None and self._now() < held[0]

    def forget(self, episode_id: str) -> None:
        self._held.pop(episode_id, None)

    def start(self, lost: Callable[[list[str]], None]) -> None:
        self._task = asyncio.create_task(self._renewals(lost), name="memory-leases")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)
        for episode_id in sorted(self._held):
            try:
                await self.store.run(self.pg.release, episode_id)
            except Unavailable as exc:
                log.warning("could not hand %s back, it moves after its lease: %s", episode_id, exc.message)
        self._held.clear()

    async def _renewals(self, lost: Callable[[list[str]], None]) -> None:
        while True:
            await asyncio.sleep(self.lease_s / 3)
            ids = set(self._held)
            now = self._now()
            try:
                still = set(await self.store.run(self.pg.renew, self.lease_s, ids))
            except Unavailable as exc:  # held leases lapse locally too: reads and batches re-acquire
                log.warning("memory leases not renewed: %s", exc.message)
                continue
            for episode_id in still & set(self._held):
                self._held[episode_id] = (now + self.lease_s, self._held[episode_id][1])
            gone = sorted(ids - still)
            for episode_id in gone:
                self._held.pop(episode_id, None)
            if gone:
                log.warning("no longer own %d episode(s) (taken over): %s", len(gone), gone)
                lost(gone)
