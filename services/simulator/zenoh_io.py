"""The simulator on Zenoh: observation publishing and the step/republish queryables.

Observations carry the episode's run token in their envelope; a step or republish call without it
is answered with an ``unauthorized`` error reply and changes nothing (``Simulator.authorize``).

Each step's observation goes to ``shared.topics.observation(episode_id)`` as
``pack_observation(ObservationHeader, frame)`` with the :class:`Envelope` (producer "simulator",
per-episode ``seq``, ``attempt`` = republish count of the step) in the attachment, put with
congestion control DROP: a lost frame is recovered by the orchestrator through the republish
queryable, never by blocking the simulator.

By reference (``frames_by_reference``) the observation's frame section is empty and the frame
waits in a :class:`~services.simulator.frame_store.FrameStore` under ``topics.frame(episode, seq)``
for the worker the dispatcher assigns: the frame crosses the router once instead of twice through
the dispatcher, but the worker's fetch is one more round trip. Inline (the default) the observation
carries the frame; on one host Zenoh's shared memory makes those hops cheap, and
``geonav bench transport``'s dispatch section measured the inline path as fast or faster there.

Replicas (a shared log, :mod:`services.simulator.durable`) all declare the two queryables and the
orchestrator asks every one of them: a replica that does not own the episode while another live
replica's lease runs sends no reply at all (not a ``conflict`` the querier would have to sort
out), so the owner's is the one answer. A non-owner asked once the lease lapsed takes the episode
over (acquire, replay) and answers; of two that race for it the lease row lets one win and the
other stays silent, and an owner that lost it meanwhile is fenced at its next write and goes
silent too. No answer at all (the owner died, its lease still runs) is the querier's retry.
"""

from __future__ import annotations

import logging

from pydantic import ValidationError

from services.simulator.episode import SimEpisode
from services.simulator.frame_store import FrameStore
from services.simulator.state import SimState
from shared import topics
from shared.bus import Answer, Bus, IncomingQuery
from shared.errors import InvalidInput
from shared.frames import encode_frame, pack_observation
from shared.pglease import NotOwner
from shared.schemas.episode import RepublishCall, StepCall
from shared.schemas.observation import Envelope, FrameEncoding, ObservationHeader

log = logging.getLogger("geonav.simulator.zenoh")
PRODUCER = "simulator"


class ObservationPublisher:
    def __init__(
        self, bus: Bus, encoding: FrameEncoding, jpeg_quality: int = 90, store: FrameStore | None = None
    ) -> None:
        self.bus = bus
        self.encoding = encoding
        self.jpeg_quality = jpeg_quality
        self.store = store  # None: frames travel inline on the observation
        self.published = 0

    def payload(self, ep: SimEpisode) -> tuple[bytes, bytes]:
        """(payload, attachment) of the episode's current observation; advances its ``seq``."""
        frame = encode_frame(ep.frame(), self.encoding, jpeg_quality=self.jpeg_quality)
        env = Envelope(
            episode_id=ep.id,
            step=ep.step,
            seq=ep.seq,
            producer=PRODUCER,
            schema_ref=ObservationHeader.schema_id(),
            attempt=ep.attempt,
            run_token=ep.run_token,
        )
        ep.seq += 1
        if self.store is not None:
            self.store.hold(ep.id, env.seq, frame, ep.run_token)
            frame = b""
        return pack_observation(ep.header(self.encoding), frame), env.to_bytes()

    async def publish(self, ep: SimEpisode) -> None:
        payload, attachment = self.payload(ep)
        await self.bus.put(topics.observation(ep.id), payload, attachment=attachment, drop=True)
        self.published += 1


def _parse(model: type[StepCall] | type[RepublishCall], data: bytes) -> StepCall | RepublishCall:
    try:
        return model.model_validate_json(data)
    except ValidationError as exc:
        e = exc.errors()[0]
        raise InvalidInput(f"bad {model.schema_name}: {'.'.join(str(p) for p in e['loc'])}: {e['msg']}") from None


def declare_rpcs(bus: Bus, state: SimState) -> None:
    """Serve ``sim_step_rpc`` and ``sim_republish_rpc`` (503-style errors while the world loads)."""

    async def on_step(q: IncomingQuery) -> Answer | None:
        call = _parse(StepCall, q.payload)
        assert isinstance(call, StepCall)
        try:
            result = await state.step(call.episode_id, call.action, "zenoh", call.expect_step, call.run_token)
        except NotOwner as exc:
            _silent("step", exc)
            return None
        return Answer(result.to_bytes())

    async def on_republish(q: IncomingQuery) -> Answer | None:
        call = _parse(RepublishCall, q.payload)
        assert isinstance(call, RepublishCall)
        try:
            return Answer((await state.republish(call.episode_id, call.run_token)).to_bytes())
        except NotOwner as exc:
            _silent("republish", exc)
            return None

    bus.declare_queryable(topics.sim_step_rpc(), on_step)
    bus.declare_queryable(topics.sim_republish_rpc(), on_republish)


def _silent(what: str, exc: NotOwner) -> None:
    """No reply: another replica owns the episode and answers (or, dead, is retried until it lapses)."""
    log.debug("%s not answered: %s", what, exc.message)
