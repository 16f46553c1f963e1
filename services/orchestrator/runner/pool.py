"""The run queue: N episodes in parallel, a bounded backlog, restart recovery, cancellation.

Accepted episodes are rows in the store first and queue entries second, so the queue can be
rebuilt from the store after a crash: queued episodes run in acceptance order and interrupted ones
(status ``running``) are re-run from the start, deterministically, under the same id.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

from services.orchestrator.backends import Backends
from services.orchestrator.events import EventHub
from services.orchestrator.runner.episode import EpisodeRunner
from services.orchestrator.storage import EpisodeStore
from shared.errors import Conflict, GeoNavError, TooManyRequests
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
        self.completed = 0

    async def start(self) -> None:
        recovered = self.store.unfinished()
        for episode_id in recovered:
            self._queue.put_nowait(episode_id)
        if recovered:
            log.info("recovered %d unfinished episode(s) from the store", len(recovered))
        self._workers = [
            asyncio.create_task(self._work(i), name=f"runner-{i}") for i in range(self.settings.parallel_episodes)
        ]

    async def stop(self) -> None:
        for t in self._workers:
            t.cancel()
        await asyncio.gather(*self._workers, return_exceptions=True)
        # Episodes cut short here stay "running" in the store and are re-run on the next start.

    def admit(self) -> None:
        """Raise 429 when the backlog is full (checked before the episode is stored)."""
        active = self.store.count_active()
        if active >= self.settings.queue_size:
            retry = max(1.0, 5.0 * active / max(1, self.settings.parallel_episodes))
            raise TooManyRequests(f"run queue is full ({active} episodes queued or running)", retry_after=retry)

    def submit(self, episode_id: str) -> None:
        self._queue.put_nowait(episode_id)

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
            if self.store.status_of(episode_id) not in (EpisodeState.QUEUED, EpisodeState.RUNNING):
                continue  # cancelled while queued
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
            finally:
                self._running.pop(episode_id, None)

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
                    self.store.update_info(
                        episode_id,
                        step=data["step"],
                        pose=data["pose"],
                        stage=data.get("stage"),
                        distance=data.get("distance_to_goal"),
                    )
            elif kind == "start":
                self.store.update_info(
                    episode_id, map_name=data["map"], instruction=data["instruction"], difficulty=data["difficulty"]
                )

        runner = EpisodeRunner(episode_id, request, self.backends, self.settings, emit)
        try:
            metrics = await runner.run_task()
        except asyncio.CancelledError:
            if self.store.status_of(episode_id) is EpisodeState.CANCELLED:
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
            self.store.finish(episode_id, EpisodeState.FAILED, error=exc.message)
            self.hub.emit(episode_id, "status", {"status": "failed", "error": exc.message})
            self.hub.close(episode_id)
            await self._release(episode_id)
            return
        except Exception as exc:  # a bug must fail this episode, not the runner
            log.exception("episode %s crashed", episode_id)
            self._record_progress(episode_id)
            self.store.finish(episode_id, EpisodeState.FAILED, error=f"internal error: {type(exc).__name__}: {exc}")
            self.hub.emit(episode_id, "status", {"status": "failed", "error": str(exc)})
            self.hub.close(episode_id)
            await self._release(episode_id)
            return
        usage = getattr(runner, "usage", None)
        last = metrics.distances[-1] if metrics is not None and metrics.distances else None
        steps = metrics.steps if metrics is not None else runner.steps
        self.store.update_info(episode_id, step=steps, distance=last, usage=usage.as_dict() if usage else None)
        self.store.finish(episode_id, EpisodeState.FINISHED, metrics=metrics)
        self.hub.emit(episode_id, "status", {"status": "finished"})
        self.hub.close(episode_id)
        self.completed += 1
        await self._release(episode_id)

    def _record_progress(self, episode_id: str) -> None:
        """Store how far a run that ends early really got (its last applied step, pose, stage).

        While it runs the row is refreshed only every few steps; a run that failed waiting at step 5
        read step 1 (the view of a live run comes from its events, an ended one's from the row).
        """
        for event in reversed(self.hub.history(episode_id)):
            if event.kind == "step":
                d = event.data
                self.store.update_info(
                    episode_id, step=d["step"], pose=d["pose"], stage=d.get("stage"), distance=d.get("distance_to_goal")
                )
                return

    async def _release(self, episode_id: str) -> None:
        try:
            await self.backends.release(episode_id)
        except GeoNavError as exc:
            log.info("could not release %s: %s", episode_id, exc.message)
