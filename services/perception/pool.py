"""Membership and load of the perception workers, as the dispatcher sees them.

Membership comes from liveliness tokens: a PUT adds (or restores) a worker, a DELETE removes it and
hands back its in-flight frames for re-dispatch. A dispatch that gets no reply marks the worker
unusable until its token appears again (or a liveliness snapshot still lists it after a cool-down):
without that, the few milliseconds between a crash and the DELETE are enough to spin retries on a
dead worker.

Each worker also has a :class:`~services.perception.breaker.Breaker` that error replies count
against. Breakers are kept by worker id across a leave and a re-join, so a failing worker cannot
clear its record by re-declaring its token; only a successful job closes one.

Selection, deterministic for a given history:

1. only workers that are usable, have spare capacity and whose breaker admits a job;
2. workers that have not already failed this frame, whenever one is eligible at all (even if it is
   busy right now: the frame then waits for it rather than go back to the worker that failed it);
3. a half-open worker first (its single trial is how a recovered worker gets back in), then fewest
   consecutive failures (an instantly failing worker has no frames in flight and would otherwise
   look least loaded), fewest in flight, fewest answered, worker id.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Collection, Iterable
from dataclasses import dataclass, field

from services.perception.breaker import Breaker, BreakerPolicy, BreakerState, Clock
from shared.schemas.detection import WorkerStatus

MAX_REMEMBERED = 256  # breakers kept by id, those of workers that left included


@dataclass
class WorkerState:
    worker_id: str
    breaker: Breaker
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
            breaker=self.breaker.state.value,
            consecutive_failures=self.breaker.consecutive,
            trips=self.breaker.trips,
            retry_in_s=round(self.breaker.retry_in(), 3),
        )

    def rank(self) -> tuple[bool, int, int, int, str]:
        trial = self.breaker.state is BreakerState.HALF_OPEN
        return (not trial, self.breaker.consecutive, len(self.inflight), self.processed + self.failures, self.worker_id)


class WorkerPool:
    def __init__(self, max_inflight: int, policy: BreakerPolicy | None = None, clock: Clock = time.monotonic) -> None:
        self.max_inflight = max_inflight
        self.policy = policy or BreakerPolicy()
        self.clock = clock
        self.workers: dict[str, WorkerState] = {}
        self.breakers: dict[str, Breaker] = {}  # by worker id, outliving a leave (see module doc)
        self.changed = asyncio.Event()  # set whenever capacity may have appeared

    def _notify(self) -> None:
        self.changed.set()

    def add(self, worker_id: str) -> None:
        state = self.workers.get(worker_id)
        if state is None:
            breaker = self.breakers.setdefault(worker_id, Breaker(self.policy, self.clock))
            self.workers[worker_id] = WorkerState(worker_id, breaker)
            self._forget_oldest_absent()
        else:
            state.usable = True
        self._notify()

    def remove(self, worker_id: str) -> list[int]:
        """Forget a worker; the frame ids it had in flight (their attempt tasks are cancelled)."""
        state = self.workers.pop(worker_id, None)
        if state is None:
            return []
        for job_id, task in state.inflight.items():
            task.cancel()
            state.breaker.abandoned(job_id)
        if state.breaker.state is BreakerState.CLOSED and state.breaker.consecutive == 0:
            del self.breakers[worker_id]  # nothing to remember: a clean worker leaves no trace
        self._notify()
        return list(state.inflight)

    def _forget_oldest_absent(self) -> None:
        """Bound the records of workers that left (ids that come and go must not grow memory)."""
        excess = len(self.breakers) - MAX_REMEMBERED
        if excess > 0:
            for wid in [w for w in self.breakers if w not in self.workers][:excess]:
                del self.breakers[wid]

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

    def pick(self, avoid: Collection[str] = ()) -> WorkerState | None:
        """The worker the next attempt of a frame goes to; ``avoid``: the workers that failed it."""
        eligible = [w for w in self.workers.values() if w.usable and w.breaker.allows()]
        fresh = [w for w in eligible if w.worker_id not in avoid]
        free = [w for w in fresh or eligible if len(w.inflight) < self.max_inflight]
        return min(free, key=WorkerState.rank, default=None)

    def has_capacity(self) -> bool:
        return any(
            w.usable and w.breaker.allows() and len(w.inflight) < self.max_inflight for w in self.workers.values()
        )

    def usable_count(self) -> int:
        return sum(1 for w in self.workers.values() if w.usable)

    def quarantined(self) -> list[str]:
        """Live workers whose breaker is open or half-open, by id."""
        return sorted(wid for wid, w in self.workers.items() if w.breaker.quarantined)

    def next_trial_in(self) -> float | None:
        """Seconds until the next open breaker of a live worker turns half-open (None: none is open)."""
        waits = [w.breaker.retry_in() for w in self.workers.values() if w.breaker.state is BreakerState.OPEN]
        return min(waits, default=None)

    def inflight(self) -> int:
        return sum(len(w.inflight) for w in self.workers.values())

    def statuses(self) -> list[WorkerStatus]:
        return [self.workers[k].status() for k in sorted(self.workers)]
