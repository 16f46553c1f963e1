"""``/health``'s word on the episode store: unready, with the reason, while the database is unreachable.

A replica that cannot reach the store can neither accept an episode (nothing it could persist) nor
renew its leases, so a load balancer should stop sending it traffic: the check asks the store a
trivial question. It is asked at most once per ``every_s`` whatever the probe rate (each call is a
round trip on the event loop, like every store call), and the answer in between is the last one.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from services.orchestrator.storage import EpisodeStore
from shared.errors import Unavailable


class StoreReadiness:
    """A :data:`shared.service.ReadinessCheck`: None while the store answers, else why it does not."""

    def __init__(
        self, store: EpisodeStore, *, every_s: float = 1.0, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.store, self.every_s, self.clock = store, every_s, clock
        self._asked_at: float | None = None
        self._reason: str | None = None

    def __call__(self) -> str | None:
        now = self.clock()
        if self._asked_at is None or now - self._asked_at >= self.every_s:
            self._asked_at = now
            try:
                self.store.schema_version()
                self._reason = None
            except Unavailable as exc:
                self._reason = exc.message
        return self._reason
