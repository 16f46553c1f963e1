"""A worker fetches the frame of a job sent by reference (the job's observation has no frame bytes).

The simulator holds each frame it published by reference under ``topics.frame(episode, seq)``
(:mod:`services.simulator.frame_store`); the job's envelope names both, and its run token is the
query's payload, so the simulator hands an episode's camera only to a job of the episode's run.
A frame that cannot be fetched is that frame's failure, not the worker's: the worker answers with a
batch whose ``error`` says why (the dispatcher publishes it, the step is never silently lost),
exactly as for a frame that arrived inline but could not be decoded.
"""

from __future__ import annotations

import json

from shared import topics
from shared.bus import Bus
from shared.errors import BusError, Unavailable, UpstreamError
from shared.schemas.observation import Envelope

#: A fetch is one small query and a reply of at most a few MB on the host or the link; a simulator
#: that has not answered in this long is not going to before the dispatcher's job timeout.
FETCH_TIMEOUT_S = 5.0


async def fetch_frame(bus: Bus, envelope: Envelope, timeout: float = FETCH_TIMEOUT_S) -> bytes:
    """The frame bytes the simulator holds for ``envelope``; Unavailable or UpstreamError saying why not."""
    key = topics.frame(envelope.episode_id, envelope.seq)
    token = (envelope.run_token or "").encode()
    try:
        replies = await bus.get(key, payload=token, timeout=timeout)
    except BusError as exc:
        raise Unavailable(f"frame fetch {key} failed: {exc.message}") from exc
    if not replies:
        raise Unavailable(f"no simulator answered the frame fetch {key} within {timeout:.1f} s")
    reply = replies[0]
    if reply.ok:
        return reply.payload
    try:
        message = str(json.loads(reply.payload).get("message", ""))
    except (ValueError, AttributeError):
        message = reply.payload[:200].decode(errors="replace")
    raise UpstreamError(f"the simulator refused the frame fetch {key}: {message}")
