"""A circuit breaker for the LLM endpoint: fail fast while it is down, probe it again later.

closed → (``failures`` consecutive failures) → open → (``reset_s`` elapsed) → half-open: one probe
call goes through; success closes, failure reopens. Failures are server-side (timeouts, refused
connections, 5xx, 429); a malformed reply is the model's fault, not the endpoint's, and does not count.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from enum import StrEnum


class BreakerState(StrEnum):
    CLOSED = "closed"
    OPEN = "open"
    HALF_OPEN = "half_open"


class CircuitBreaker:
    def __init__(self, failures: int, reset_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.threshold = failures
        self.reset_s = reset_s
        self.clock = clock
        self._state = BreakerState.CLOSED
        self._count = 0
        self._opened_at = 0.0
        self._probing = False

    @property
    def state(self) -> BreakerState:
        if self._state is BreakerState.OPEN and self.clock() - self._opened_at >= self.reset_s:
            return BreakerState.HALF_OPEN
        return self._state

    def allow(self) -> bool:
        """May a call go out now? (In half-open state, only one probe at a time.)"""
        state = self.state
        if state is BreakerState.CLOSED:
            return True
        if state is BreakerState.HALF_OPEN and not self._probing:
            self._state = BreakerState.HALF_OPEN
            self._probing = True
            return True
        return False

    def retry_in(self) -> float:
        return max(0.0, self.reset_s - (self.clock() - self._opened_at))

    def success(self) -> None:
        self._state = BreakerState.CLOSED
        self._count = 0
        self._probing = False

    def failure(self) -> None:
        self._count += 1
        if self._state is BreakerState.HALF_OPEN or self._count >= self.threshold:
            self._state = BreakerState.OPEN
            self._opened_at = self.clock()
        self._probing = False

    def release(self) -> None:
        """A probe ended without a verdict on the endpoint (e.g. the reply was malformed)."""
        self._probing = False
