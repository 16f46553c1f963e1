"""How a step waits for memory's acknowledgement, and what it does while it waits.

Two reasons keep an ack away, and they need opposite answers:

* **A frame lost on its way** (a worker died, a batch was dropped) while memory is up. The frame is
  republished every ``step_timeout_s``, at most ``step_retries`` times; after that the step fails,
  because waiting longer on a healthy memory would not help.
* **Memory is down** (killed, restarting, rebuilding its episodes, cut off from the router). Nothing
  can be applied until it is back, so republishing is pointless and must not use up the retries.
  The step waits for memory to be ready again, for at most ``dependency_retry_s`` of down time in
  all (the same window every other call to a restarting service gets), and republishes the moment
  it is: the episode resumes where it stopped instead of failing.

Each change between the two is reported through ``on_hold`` so the episode's trace says why it
paused and for how long.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

from shared.errors import Unavailable, UpstreamTimeout

log = logging.getLogger("geonav.orchestrator.waiting")

#: How often a down memory is asked whether it is ready again (one cheap GET /health).
PROBE_EVERY_S = 0.5

#: ``None`` when memory is ready, else why it is not.
Probe = Callable[[], Awaitable[str | None]]
Republish = Callable[[], Awaitable[None]]
OnHold = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class AckPatience:
    timeout_s: float  # one try: how long an ack may take while memory is up
    retries: int  # republishes of a lost frame while memory is up
    down_s: float  # down time of memory a step rides out, in all
    probe_every_s: float = PROBE_EVERY_S


async def await_applied(
    what: str,
    ack: asyncio.Future[Any],
    patience: AckPatience,
    *,
    probe: Probe,
    republish: Republish,
    on_hold: OnHold | None = None,
) -> int:
    """Wait until ``ack`` resolves; the republishes spent on lost frames (down time spends none).

    Raises UpstreamTimeout when memory is up and every retry is spent, Unavailable when memory has
    been down for longer than ``patience.down_s``. ``ack`` is cancelled on either.
    """
    tries = 0
    down_since: float | None = None
    down_total = 0.0
    try:
        while True:
            wait = patience.probe_every_s if down_since is not None else patience.timeout_s
            try:
                await asyncio.wait_for(asyncio.shield(ack), wait)
                return tries
            except TimeoutError:
                pass
            why = await probe()
            now = time.monotonic()
            if why is not None:
                if down_since is None:
                    down_since = now
                    log.warning("%s waits for memory: %s", what, why)
                    _report(on_hold, f"memory unavailable: {why}", down_total)
                if down_total + (now - down_since) > patience.down_s:
                    raise Unavailable(f"{what} was never applied: memory unavailable for {patience.down_s:g}s ({why})")
                continue
            if down_since is not None:
                down_total += now - down_since
                down_since = None
                log.warning("%s: memory is back after %.1fs; republishing the frame", what, down_total)
                _report(on_hold, "memory is back", down_total, resumed=True)
            elif tries == patience.retries:
                raise UpstreamTimeout(
                    f"{what} was never applied by memory ({patience.retries + 1} tries of {patience.timeout_s:.0f}s)"
                )
            else:
                tries += 1
                log.warning("%s not applied after %.1fs: republishing the frame", what, patience.timeout_s)
            await republish()
    except BaseException:
        ack.cancel()
        raise


def _report(on_hold: OnHold | None, reason: str, waited_s: float, *, resumed: bool = False) -> None:
    if on_hold is not None:
        on_hold({"on": "memory", "reason": reason[:300], "waited_s": round(waited_s, 2), "resumed": resumed})
