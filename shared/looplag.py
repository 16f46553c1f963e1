"""Event-loop lag: how late the loop runs a callback that was due, exported in ``/metrics``.

A coroutine that computes for 20 ms (an HSG apply, a render, a blocking commit) delays every other
request, bus message and ack on that loop by as much, and no per-route latency shows it. A task that
asks to wake every ``interval_s`` and records how late it woke measures exactly that delay, whatever
caused it (the loop blocked, or the process waiting for a CPU). ``geonav bench perf`` reads the
histogram before and after a phase and reports the difference.

Usage: create the monitor with the app (its metrics are registered once), run it in the lifespan::

    lag = LoopLagMonitor(registry)
    async with lag.running():
        yield
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from prometheus_client import CollectorRegistry, Gauge, Histogram

#: Lag buckets (seconds): sub-millisecond is a free loop, tens of milliseconds a stall.
LAG_BUCKETS = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5)
INTERVAL_S = 0.05  # 20 wake-ups a second: negligible work, and a stall of 50 ms or more is never missed
HISTOGRAM = "geonav_loop_lag_seconds"
MAX_GAUGE = "geonav_loop_lag_max_seconds"


class LoopLagMonitor:
    """Wakes every ``interval_s`` and observes the delay between when it was due and when it ran."""

    def __init__(self, registry: CollectorRegistry, interval_s: float = INTERVAL_S) -> None:
        self.interval_s = interval_s
        self.histogram = Histogram(
            HISTOGRAM, "How late the event loop ran a callback that was due", registry=registry, buckets=LAG_BUCKETS
        )
        self.max = Gauge(MAX_GAUGE, "The largest event-loop lag since start", registry=registry)
        self._max = 0.0

    def observe(self, lag_s: float) -> None:
        lag_s = max(lag_s, 0.0)
        self.histogram.observe(lag_s)
        if lag_s > self._max:
            self._max = lag_s
            self.max.set(lag_s)

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            due = loop.time() + self.interval_s
            await asyncio.sleep(self.interval_s)
            self.observe(loop.time() - due)

    @asynccontextmanager
    async def running(self) -> AsyncIterator[LoopLagMonitor]:
        """Measure for the duration of the block (a lifespan: the metrics outlive a restart of it)."""
        task = asyncio.create_task(self.run(), name="loop-lag")
        try:
            yield self
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
