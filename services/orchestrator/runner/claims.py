"""Which episodes this orchestrator replica runs: claimed from the shared store under a lease.

Every replica (one by default, several on a shared PostgreSQL database) takes queued or orphaned
episodes with :meth:`EpisodeStore.claim` — a row lock makes each episode one replica's — and renews
its leases every third of their length. An episode whose lease is not renewed in time (its replica
died, hung or lost the database) is claimed by another replica and re-run from the start, as after
a restart. A replica that finds an episode missing from its renewal (taken over, or cancelled
through another replica) stops running it.

The owner name should be stable per replica (default ``orchestrator``; in Kubernetes the pod name):
a replica that restarts under the same name renews first and so gets its own episodes back at once
instead of after the lease.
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

    def start(self) -> None:
        """Take back what this owner held before a restart, then claim and renew in the background."""
        try:
            for episode_id in self.store.renew(self.owner, lease_s=self.lease_s):
                self._held.add(episode_id)
                self._take(episode_id)
        except Unavailable as exc:
            self._note_down(exc)
        self._task = asyncio.create_task(self._loop(), name="episode-claims")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    def wake(self) -> None:
        """An episode was accepted here: claim now rather than at the next poll."""
        self._wake.set()

    def done(self, episode_id: str) -> None:
        self._held.discard(episode_id)

    def held(self) -> set[str]:
        return set(self._held)

    async def _loop(self) -> None:
        loop = asyncio.get_running_loop()
        renewed = loop.time()
        while True:
            try:
                if loop.time() - renewed >= self.lease_s / 3:
                    self._renew()
                    renewed = loop.time()
                self._claim()
                self._down_since = None
            except Unavailable as exc:
                self._note_down(exc)
            self._wake.clear()
            try:
                await asyncio.wait_for(self._wake.wait(), self.poll_s)
            except TimeoutError:
                pass

    def _claim(self) -> None:
        wanted = self._wanted()
        if wanted <= 0:
            return
        for episode_id in self.store.claim(self.owner, lease_s=self.lease_s, limit=wanted):
            self._held.add(episode_id)
            self._take(episode_id)

    def _renew(self) -> None:
        still = set(self.store.renew(self.owner, lease_s=self.lease_s))
        gone = sorted(self._held - still)
        self._held &= still
        if gone:
            log.warning("no longer holding %d episode(s) (taken over or cancelled elsewhere): %s", len(gone), gone)
            self._lost(gone)

    def _note_down(self, exc: Unavailable) -> None:
        if self._down_since is None:
            self._down_since = asyncio.get_running_loop().time()
            log.warning("episode store unavailable, claims paused until it is back: %s", exc.message)
