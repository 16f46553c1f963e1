"""The bus side: detections in (``topics.detections_all()``), in arrival order, one at a time.

Batches are handed to the manager sequentially, so the steps of an episode are applied in the order
the manager decides (buffering out-of-order ones). Anything that cannot be applied is dropped with a
log line and counted by reason (unknown episode, invalid payload, key/episode mismatch, …); the
producer or the orchestrator re-sends what was never acknowledged. A batch whose envelope does not
carry the episode's run token is counted (``no_token`` / ``wrong_token``) and logged once per
episode: a flood of forgeries must not become a flood of log lines.
"""

from __future__ import annotations

import logging

from pydantic import ValidationError

from services.memory.manager import EpisodeManager, ForgedBatch
from services.memory.metrics import MemoryMetrics
from shared import topics
from shared.bus import Subscription
from shared.errors import GeoNavError, NotFound
from shared.schemas.detection import DetectionBatch
from shared.schemas.observation import Envelope

log = logging.getLogger("geonav.memory.ingest")


async def consume(sub: Subscription, manager: EpisodeManager, metrics: MemoryMetrics) -> None:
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
            await manager.submit(batch, msg.payload, run_token_of(msg.attachment))
        except ForgedBatch as exc:
            if exc.first:
                log.warning("dropped %s; later ones of this episode are only counted", exc.message)
        except NotFound:
            metrics.dropped.labels("unknown_episode").inc()
            log.warning("dropped detections for unknown episode %s (step %d)", batch.episode_id, batch.step)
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
