"""The run queue: N episodes in parallel, a bounded backlog, restart recovery, cancellation.

Accepted episodes are rows in the store first and queue entries second: the queue is fed by
:class:`~services.orchestrator.runner.claims.Claims`, which takes episodes from the store under a
lease, so queued episodes run in acceptance order, interrupted ones (status ``running``, lease not
renewed) are re-run from the start, deterministically, under the same id, and several replicas on
one database never run one episode twice.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

from services.orchestrator.backends import Backends
from services.orchestrator.events import EventHub
from services.orchestrator.runner.claims import Claims
from services.orchestrator.runner.episode import EpisodeRunner
from services.orchestrator.storage import EpisodeStore
from shared.errors import Conflict, GeoNavError, TooManyRequests, Unavailable
from shared.schemas import EpisodeState
from shared.settings import OrchestratorSettings

log = logging.getLogger("geonav.orchestrator.pool")


class RunPool:
    def __init__(self, settings: OrchestratorSettings, store: EpisodeStore, hub: EventHub, backends: Backends) -> None:
        self.settings = settings
        self.store = store
        self.hub = hub
        self.backends = backends
        self._queue: asyncio.Queue[str] = asyncio.Queue()
        self._workers: list[asyncio.Task[None]] = []
        self._running: dict[str, asyncio.Task[None]] = {}
        self._lost: set[str] = set()
        self.completed = 0
        self.claims = Claims(
            store,
            settings.owner_id,
            lease_s=settings.lease_s,
            poll_s=settings.claim_poll_s,
            wanted=lambda: settings.parallel_episodes - self._queue.qsize() - len(self._running),
            take=self._queue.put_nowait,
            lost=self._on_lost,
        )

    async def start(self) -> None:
        self.claims.start()
        if self._queue.qsize():
            log.info("took back %d unfinished episode(s) of %s", self._queue.qsize(), self.settings.owner_id)
        self._workers = [
            asyncio.create_task(self._work(i), name=f"runner-{i}") for i in range(self.settings.parallel_episodes)
        ]

    async def stop(self) -> None:
        """Stop claiming, cut the runs short, then hand their episodes back.

        Handed back only once every run has stopped writing (its events flushed): another replica
        may claim them at once and re-runs them from the start, as after a crash but without
        waiting for the lease. What could not be handed back (the store is down) stays leased to
        this owner: re-run on its next start, or by another replica once the lease runs out.
        """
        await self.claims.stop()
        held = self.claims.held()  # the workers' ends drop their episode from it
        for t in self._workers:
            t.cancel()
        await asyncio.gather(*self._workers, return_exceptions=True)
        self.claims.release_held(held)

    def _on_lost(self, episode_ids: list[str]) -> None:
        """Episodes another replica took over (or that were cancelled elsewhere): stop running them."""
        for episode_id in episode_ids:
            task = self._running.get(episode_id)
            if task is not None:
                self._lost.add(episode_id)
                task.cancel()

    def admit(self) -> None:
        """Raise 429 when the backlog is full (checked before the episode is stored)."""
        active = self.store.count_active()
        if active >= self.settings.queue_size:
            retry = max(1.0, 5.0 * active / max(1, self.settings.parallel_episodes))
            raise TooManyRequests(f"run queue is full ({active} episodes queued or running)", retry_after=retry)

    def submit(self, episode_id: str) -> None:
        """An episode was stored: claim it (or whatever is older) now."""
        self.claims.wake()

    def queue_depth(self) -> int:
        return self._queue.qsize()

    def running(self) -> list[str]:
        return list(self._running)

    async def cancel(self, episode_id: str) -> EpisodeState:
        status = self.store.status_of(episode_id)
        if status in (EpisodeState.FINISHED, EpisodeState.FAILED, EpisodeState.CANCELLED):
            raise Conflict(f"episode {episode_id} is already {status.value}")
        self.store.finish(episode_id, EpisodeState.CANCELLED, error="cancelled by request")
        task = self._running.get(episode_id)
        if task is not None:
            task.cancel()
        return EpisodeState.CANCELLED

    async def _work(self, index: int) -> None:
        while True:
            episode_id = await self._queue.get()
            if episode_id not in self.claims.held() or not self._still_active(episode_id):
                self.claims.done(episode_id)
                continue  # cancelled while queued, or taken over
            task = asyncio.create_task(self._run_one(episode_id), name=f"episode-{episode_id}")
            self._running[episode_id] = task
            try:
                await task
            except asyncio.CancelledError:
                me = asyncio.current_task()
                if me is not None and me.cancelling():  # the pool itself is stopping
                    task.cancel()
                    raise
                # otherwise the episode alone was cancelled; _run_one recorded it
            except Unavailable as exc:  # the store went away while it ended: its lease lapses, it re-runs
                log.warning("episode %s not recorded, the store is unavailable: %s", episode_id, exc.message)
            finally:
                self._running.pop(episode_id, None)
                self._lost.discard(episode_id)
                self.claims.done(episode_id)
                self.claims.wake()

    def _still_active(self, episode_id: str) -> bool:
        try:
            return self.store.status_of(episode_id) in (EpisodeState.QUEUED, EpisodeState.RUNNING)
        except Unavailable:
            return False  # its lease will lapse; whoever claims it next runs it

    async def _run_one(self, episode_id: str) -> None:
        request = self.store.request_of(episode_id)
        attempt = self.store.mark_running(episode_id)
        self.hub.open(episode_id)
        self.hub.emit(episode_id, "status", {"status": "running", "attempt": attempt})
        progress: dict[str, Any] = {"n": 0}

        def emit(kind: str, data: dict[str, Any]) -> None:
            self.hub.emit(episode_id, kind, data)
            if kind == "step":
                progress["n"] += 1
                if progress["n"] % 10 == 0 or data.get("step", 0) <= 1:
                    self._progress(
                        episode_id,
                        step=data["step"],
                        pose=data["pose"],
                        stage=data.get("stage"),
                        distance=data.get("distance_to_goal"),
                    )
            elif kind == "start":
                self._progress(
                    episode_id, map_name=data["map"], instruction=data["instruction"], difficulty=data["difficulty"]
                )

        runner = EpisodeRunner(episode_id, request, self.backends, self.settings, emit)
        try:
            metrics = await runner.run_task()
        except asyncio.CancelledError:
            cancelled = self.store.status_of(episode_id) is EpisodeState.CANCELLED
            if episode_id in self._lost and not cancelled:  # another replica runs it now: write nothing more
                self.hub.discard(episode_id)
                return
            if cancelled:  # through this replica's API or another's
                self._record_progress(episode_id)
                self.hub.emit(episode_id, "status", {"status": "cancelled"})
                self.hub.close(episode_id)
                await self._release(episode_id)
                return
            self.hub.flush(episode_id)
            raise
        except GeoNavError as exc:
            log.warning("episode %s failed: %s", episode_id, exc.message)
            self._record_progress(episode_id)
            self.store.finish(episode_id, EpisodeState.FAILED, error=exc.message, owner=self.settings.owner_id)
            self.hub.emit(episode_id, "status", {"status": "failed", "error": exc.message})
            self.hub.close(episode_id)
            await self._release(episode_id)
            return
        except Exception as exc:  # a bug must fail this episode, not the runner
            log.exception("episode %s crashed", episode_id)
            self._record_progress(episode_id)
            error = f"internal error: {type(exc).__name__}: {exc}"
            self.store.finish(episode_id, EpisodeState.FAILED, error=error, owner=self.settings.owner_id)
            self.hub.emit(episode_id, "status", {"status": "failed", "error": str(exc)})
            self.hub.close(episode_id)
            await self._release(episode_id)
            return
        usage = getattr(runner, "usage", None)
        last = metrics.distances[-1] if metrics is not None and metrics.distances else None
        steps = metrics.steps if metrics is not None else runner.steps
        usage_now = usage.as_dict() if usage else None
        self.store.update_info(episode_id, owner=self.settings.owner_id, step=steps, distance=last, usage=usage_now)
        if not self.store.finish(episode_id, EpisodeState.FINISHED, metrics=metrics, owner=self.settings.owner_id):
            log.warning("episode %s finished here but another replica holds it now; its result stands", episode_id)
            self.hub.discard(episode_id)
            return
        self.hub.emit(episode_id, "status", {"status": "finished"})
        self.hub.close(episode_id)
        self.completed += 1
        await self._release(episode_id)

    def _progress(self, episode_id: str, **fields: Any) -> None:
        """Refresh the row's live fields; a store that is down costs this refresh, not the run."""
        try:
            self.store.update_info(episode_id, owner=self.settings.owner_id, **fields)
        except Unavailable as exc:
            log.info("progress of %s not stored (%s)", episode_id, exc.message)

    def _record_progress(self, episode_id: str) -> None:
        """Store how far a run that ends early really got (its last applied step, pose, stage).

        While it runs the row is refreshed only every few steps; a run that failed waiting at step 5
        read step 1 (the view of a live run comes from its events, an ended one's from the row).
        """
        for event in reversed(self.hub.history(episode_id)):
            if event.kind == "step":
                d = event.data
                self.store.update_info(
                    episode_id,
                    owner=self.settings.owner_id,
                    step=d["step"],
                    pose=d["pose"],
                    stage=d.get("stage"),
                    distance=d.get("distance_to_goal"),
                )
                return

    async def _release(self, episode_id: str) -> None:
        """Its end is recorded: no longer this replica's to renew (before the await, so a renewal
        meanwhile cannot read the finished run as taken over and cancel the release)."""
        self.claims.done(episode_id)
        try:
            await self.backends.release(episode_id)
        except GeoNavError as exc:
            log.info("could not release %s: %s", episode_id, exc.message)
