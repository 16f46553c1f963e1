"""Which episodes this orchestrator replica runs: claimed from the shared store under a lease.

Every replica (one by default, several on a shared PostgreSQL database) takes queued or orphaned
episodes with :meth:`EpisodeStore.claim` — a row lock makes each episode one replica's — and renews
its leases every third of their length. An episode whose lease is not renewed in time (its replica
died, hung or lost the database) is claimed by another replica and re-run from the start, as after
a restart. A replica that finds an episode missing from its renewal (taken over, or cancelled
through another replica) stops running it.

The owner name should be stable per replica (default ``orchestrator``; in Kubernetes the pod name):
a replica that restarts under the same name renews first and so gets its own episodes back at once
instead of after the lease. A replica that stops gracefully (SIGTERM, a rolling update, a drained
node) hands its unfinished episodes back (:meth:`Claims.release_held`), so another replica takes them
at its next poll instead of after the lease.

An idle poll only reads (:meth:`EpisodeStore.any_claimable`), and a replica that holds nothing
renews nothing: on SQLite every write statement takes the file's one writer lock, and a poll each
second that wrote would queue the API's inserts and the runs' event appends behind it.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from services.orchestrator.storage import EpisodeStore
from shared.errors import Unavailable

log = logging.getLogger("geonav.orchestrator.claims")


class Claims:
    def __init__(
        self,
        store: EpisodeStore,
        owner: str,
        *,
        lease_s: float,
        poll_s: float,
        wanted: Callable[[], int],
        take: Callable[[str], None],
        lost: Callable[[list[str]], None],
    ) -> None:
        self.store, self.owner, self.lease_s, self.poll_s = store, owner, lease_s, poll_s
        self._wanted, self._take, self._lost = wanted, take, lost
        self._wake = asyncio.Event()
        self._held: set[str] = set()
        self._task: asyncio.Task[None] | None = None
        self._down_since: float | None = None
        self._taken_back = False  # what this owner held before a restart is queued again
        self._renewed: float | None = None

    def start(self) -> None:
        """Take back what this owner held before a restart, then claim and renew in the background."""
        try:
            self._take_back()
        except Unavailable as exc:
            self._note_down(exc)
        self._task = asyncio.create_task(self._loop(), name="episode-claims")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    def release_held(self, episode_ids: set[str]) -> list[str]:
        """Hand these unfinished episodes back (a graceful stop, after the loop and the runs stopped).

        What could not be handed back (the store is down) keeps its lease and is taken over once
        that runs out, as after a crash. Returns the ids handed back."""
        released: list[str] = []
        for episode_id in sorted(episode_ids):
            try:
                self.store.release(self.owner, episode_id)
            except Unavailable as exc:
                log.warning("could not hand %s back, it is taken over after its lease: %s", episode_id, exc.message)
                continue
            released.append(episode_id)
            self._held.discard(episode_id)
        if released:
            log.info("handed back %d unfinished episode(s): %s", len(released), released)
        return released

    def wake(self) -> None:
        """An episode was accepted here: claim now rather than at the next poll."""
        self._wake.set()

    def done(self, episode_id: str) -> None:
        self._held.discard(episode_id)

    def held(self) -> set[str]:
        return set(self._held)

    async def _loop(self) -> None:
        while True:
            self.poll()
            self._wake.clear()
            try:
                await asyncio.wait_for(self._wake.wait(), self.poll_s)
            except TimeoutError:
                pass

    def poll(self) -> None:
        """One round: take back, renew when due, claim when there is room and something to claim."""
        now = asyncio.get_running_loop().time()
        try:
            if not self._taken_back:
                self._take_back()
            if self._renewed is None or now - self._renewed >= self.lease_s / 3:
                if self._held:
                    self._renew()
                self._renewed = now
            self._claim()
            self._down_since = None
        except Unavailable as exc:
            self._note_down(exc)

    def _take_back(self) -> None:
        for episode_id in self.store.renew(self.owner, lease_s=self.lease_s):
            if episode_id not in self._held:
                self._held.add(episode_id)
                self._take(episode_id)
        self._taken_back = True
        self._renewed = asyncio.get_running_loop().time()

    def _claim(self) -> None:
        wanted = self._wanted()
        if wanted <= 0 or not self.store.any_claimable():
            return
        for episode_id in self.store.claim(self.owner, lease_s=self.lease_s, limit=wanted):
            self._held.add(episode_id)
            self._take(episode_id)

    def _renew(self) -> None:
        still = set(self.store.renew(self.owner, lease_s=self.lease_s, only=self._held))
        gone = sorted(self._held - still)
        self._held &= still
        if gone:
            log.warning("no longer holding %d episode(s) (taken over or cancelled elsewhere): %s", len(gone), gone)
            self._lost(gone)

    def _note_down(self, exc: Unavailable) -> None:
        if self._down_since is None:
            self._down_since = asyncio.get_running_loop().time()
            log.warning("episode store unavailable, claims paused until it is back: %s", exc.message)
