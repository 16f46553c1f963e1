"""A consecutive-failure circuit breaker per perception worker.

Why a breaker and not just "retry elsewhere": a worker that answers every job with an error answers
fast, so it always looks least loaded and draws the next frame — one bad worker captured the pool
(269 jobs in 15 s, 53 frames lost while two healthy workers idled). The breaker takes such a worker
out of rotation after ``threshold`` consecutive failures and lets it earn its way back::

    closed ──threshold consecutive failures──▶ open ──back-off elapsed──▶ half-open
      ▲                                         ▲                            │
      └──────────── trial job succeeds ─────────┼──── trial job fails ───────┘
                                                └ (back-off doubles, up to ``max_backoff_s``)

Half-open admits exactly one trial job. Any success closes the breaker and resets the back-off; a
worker whose breaker is not closed is *quarantined*. Time comes from an injected clock so the state
machine is tested without sleeping.

Not the reasoner's ``services.reasoner.llm.breaker.CircuitBreaker``: a worker has several jobs in
flight, so the trial is known by its job id (a late failure of a job sent before the trip is not the
trial's verdict), and the open period grows, so a worker that stays broken costs ever fewer frames.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field

Clock = Callable[[], float]


class BreakerState(enum.StrEnum):
    CLOSED = "closed"
    OPEN = "open"
    HALF_OPEN = "half_open"


@dataclass(frozen=True, slots=True)
class BreakerPolicy:
    """When a breaker opens and how long it stays open."""

    threshold: int = 3  # consecutive failures that open a closed breaker
    backoff_s: float = 1.0  # first open period
    max_backoff_s: float = 30.0  # the open period doubles per failed trial up to this
    factor: float = 2.0

    def __post_init__(self) -> None:
        assert self.threshold >= 1, "a breaker needs a threshold of at least one failure"
        assert 0.0 < self.backoff_s <= self.max_backoff_s, "need 0 < backoff_s <= max_backoff_s"
        assert self.factor >= 1.0, "the back-off may not shrink"


@dataclass
class Breaker:
    policy: BreakerPolicy
    clock: Clock = time.monotonic
    consecutive: int = 0  # failures since the last success
    trips: int = 0  # transitions to open, re-opens after a failed trial included
    trial: int | None = None  # id of the job sent as the half-open trial
    _open: bool = False
    _backoff_s: float = 0.0
    _open_until: float = field(default=0.0)

    @property
    def state(self) -> BreakerState:
        if not self._open:
            return BreakerState.CLOSED
        if self.clock() >= self._open_until:
            return BreakerState.HALF_OPEN
        return BreakerState.OPEN

    @property
    def quarantined(self) -> bool:
        return self._open

    def allows(self) -> bool:
        """May a new job be sent now (closed, or half-open with no trial out yet)?"""
        state = self.state
        return state is BreakerState.CLOSED or (state is BreakerState.HALF_OPEN and self.trial is None)

    def retry_in(self) -> float:
        """Seconds until an open breaker admits its trial (0 when it is not open)."""
        return max(self._open_until - self.clock(), 0.0) if self._open else 0.0

    def dispatched(self, job: int) -> None:
        """Job ``job`` was sent; in half-open it is the one trial."""
        if self.state is BreakerState.HALF_OPEN:
            self.trial = job

    def success(self) -> None:
        """Any answer closes the breaker: the worker evidently works again."""
        self.consecutive = 0
        self.trial = None
        self._open = False
        self._backoff_s = 0.0

    def failure(self, job: int) -> bool:
        """Record that ``job`` failed; True when this opened the breaker (a trip)."""
        self.consecutive += 1
        if self._open:
            if job != self.trial:  # sent before the trip, already paid for by opening
                return False
            self.trial = None
            self._backoff_s = min(self._backoff_s * self.policy.factor, self.policy.max_backoff_s)
        elif self.consecutive >= self.policy.threshold:
            self._open = True
            self._backoff_s = self.policy.backoff_s
        else:
            return False
        self._open_until = self.clock() + self._backoff_s
        self.trips += 1
        return True

    def abandoned(self, job: int) -> None:
        """Job ``job`` ended without a verdict (its worker left): free the trial slot."""
        if job == self.trial:
            self.trial = None
