"""Membership and load of the perception workers, as the dispatcher sees them.

Membership comes from liveliness tokens: a PUT adds (or restores) a worker, a DELETE removes it and
hands back its in-flight frames for re-dispatch. A dispatch that gets no reply marks the worker
unusable until its token appears again (or a liveliness snapshot still lists it after a cool-down):
without that, the few milliseconds between a crash and the DELETE are enough to spin retries on a
dead worker. Selection is least-loaded (fewest frames in flight), ties broken by fewest processed
then by id, so the choice is deterministic for a given history.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

from shared.schemas.detection import WorkerStatus


@dataclass
class WorkerState:
    worker_id: str
    usable: bool = True
    unusable_since: float = 0.0
    inflight: dict[int, asyncio.Task[None]] = field(default_factory=dict)  # frame id → attempt task
    processed: int = 0
    failures: int = 0
    latency_total_s: float = 0.0

    def status(self) -> WorkerStatus:
        mean = self.latency_total_s / self.processed * 1000.0 if self.processed else 0.0
        return WorkerStatus(
            worker_id=self.worker_id,
            usable=self.usable,
            inflight=len(self.inflight),
            processed=self.processed,
            failures=self.failures,
            mean_latency_ms=round(mean, 3),
        )


class WorkerPool:
    def __init__(self, max_inflight: int) -> None:
        self.max_inflight = max_inflight
        self.workers: dict[str, WorkerState] = {}
        self.changed = asyncio.Event()  # set whenever capacity may have appeared

    def _notify(self) -> None:
        self.changed.set()

    def add(self, worker_id: str) -> None:
        state = self.workers.get(worker_id)
        if state is None:
            self.workers[worker_id] = WorkerState(worker_id)
        else:
            state.usable = True
        self._notify()

    def remove(self, worker_id: str) -> list[int]:
        """Forget a worker; the frame ids it had in flight (their attempt tasks are cancelled)."""
        state = self.workers.pop(worker_id, None)
        if state is None:
            return []
        for task in state.inflight.values():
            task.cancel()
        self._notify()
        return list(state.inflight)

    def mark_unusable(self, worker_id: str) -> None:
        state = self.workers.get(worker_id)
        if state is not None and state.usable:
            state.usable = False
            state.unusable_since = time.monotonic()

    def restore_listed(self, alive: Iterable[str], cool_down_s: float) -> None:
        """Workers still listed alive after ``cool_down_s`` of being unusable become usable again."""
        now = time.monotonic()
        for wid in alive:
            state = self.workers.get(wid)
            if state is not None and not state.usable and now - state.unusable_since >= cool_down_s:
                state.usable = True
                self._notify()

    def pick(self) -> WorkerState | None:
        """The least-loaded usable worker with spare capacity."""
        best: WorkerState | None = None
        for w in self.workers.values():
            if not w.usable or len(w.inflight) >= self.max_inflight:
                continue
            if best is None or (len(w.inflight), w.processed, w.worker_id) < (
                len(best.inflight),
                best.processed,
                best.worker_id,
            ):
                best = w
        return best

    def usable_count(self) -> int:
        return sum(1 for w in self.workers.values() if w.usable)

    def inflight(self) -> int:
        return sum(len(w.inflight) for w in self.workers.values())

    def statuses(self) -> list[WorkerStatus]:
        return [self.workers[k].status() for k in sorted(self.workers)]
