"""The bus side: detections in (``topics.detections_all()``), in arrival order, one at a time.

Batches are handed to the manager sequentially, so the steps of an episode are applied in the order
the manager decides (buffering out-of-order ones). Anything that cannot be applied is dropped with a
log line and counted by reason (unknown episode, invalid payload, key/episode mismatch, …); the
producer or the orchestrator re-sends what was never acknowledged. A batch whose envelope does not
carry the episode's run token is counted (``no_token`` / ``wrong_token``) and logged once per
episode: a flood of forgeries must not become a flood of log lines. For the same reason batches of an
*unknown* episode (made-up ids need no token to be tried) are counted every one but logged at most
once per :data:`UNKNOWN_LOG_EVERY_S`, with how many were dropped since the last line.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from pydantic import ValidationError

from services.memory.manager import EpisodeManager, ForgedBatch
from services.memory.metrics import MemoryMetrics
from services.memory.ownership import NotOwner
from shared import topics
from shared.bus import Subscription
from shared.errors import GeoNavError, NotFound
from shared.schemas.detection import DetectionBatch
from shared.schemas.observation import Envelope

log = logging.getLogger("geonav.memory.ingest")

UNKNOWN_LOG_EVERY_S = 10.0


@dataclass
class Throttle:
    """One log line per ``every_s`` for one kind of drop; :meth:`hit` says how many to report."""

    every_s: float
    clock: Callable[[], float] = time.monotonic
    _since: int = 0
    _last: float | None = field(default=None, repr=False)

    def hit(self) -> int:
        """Count one drop; the number dropped since the last line when a line is due now, else 0."""
        self._since += 1
        now = self.clock()
        if self._last is not None and now - self._last < self.every_s:
            return 0
        self._last, count, self._since = now, self._since, 0
        return count


async def consume(
    sub: Subscription, manager: EpisodeManager, metrics: MemoryMetrics, *, unknown: Throttle | None = None
) -> None:
    unknown = unknown or Throttle(UNKNOWN_LOG_EVERY_S)
    async for msg in sub:
        try:
            batch = DetectionBatch.model_validate_json(msg.payload)
        except ValidationError as exc:
            e = exc.errors()[0]
            metrics.dropped.labels("invalid").inc()
            log.warning(
                "dropped an invalid DetectionBatch on %s: %s: %s", msg.key, ".".join(map(str, e["loc"])), e["msg"]
            )
            continue
        try:
            key_episode = topics.episode_of(msg.key)
        except ValueError:
            key_episode = ""
        if key_episode != batch.episode_id:
            metrics.dropped.labels("key_mismatch").inc()
            log.warning("dropped detections of %s published on %s", batch.episode_id, msg.key)
            continue
        try:
            await manager.take(batch, msg.payload, run_token_of(msg.attachment))
        except NotOwner:  # another replica's episode: it takes the batch (memory/ownership.py)
            metrics.dropped.labels("not_owner").inc()
        except ForgedBatch as exc:
            if exc.first:
                log.warning("dropped %s; later ones of this episode are only counted", exc.message)
        except NotFound:
            metrics.dropped.labels("unknown_episode").inc()
            if count := unknown.hit():
                log.warning(
                    "dropped %d batch(es) for unknown episodes, the last %s (step %d); at most one line per %.0f s",
                    count, batch.episode_id, batch.step, unknown.every_s,
                )  # fmt: skip
        except GeoNavError as exc:
            metrics.dropped.labels(exc.code).inc()
            log.warning("dropped step %d of %s: %s", batch.step, batch.episode_id, exc.message)
        except Exception:  # a bug in one batch must not stop the subscription; the manager reloaded
            metrics.dropped.labels("internal").inc()
            log.exception("step %d of %s failed", batch.step, batch.episode_id)


def run_token_of(attachment: bytes | None) -> str | None:
    """The run token of a batch's envelope; None when there is no readable envelope (then the batch
    is refused as carrying no token, the same as one whose envelope omits it)."""
    if not attachment:
        return None
    try:
        return Envelope.from_bytes(attachment).run_token
    except ValidationError:
        return None
