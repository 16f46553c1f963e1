"""The frames the simulator published by reference, until the worker assigned to each fetches it.

Why: a raw 512² frame is 786 KB. Put inline on the observation it crossed the router twice more
than it had to (simulator → router → dispatcher → router → worker), and the dispatcher copied it
in and out of Python only to read its header. By reference, the observation carries the header
alone; the dispatcher assigns a worker as before and that worker asks
``topics.frame(episode, seq)`` for the bytes: simulator → router → worker, the one hop that does
work (Zenoh shared memory between processes of one host, a plain link across hosts).

The store answers on the Zenoh thread (:meth:`shared.bus.Bus.declare_direct_queryable`): a fetch
never waits behind a step that the event loop is rendering. A lock guards the two dicts, since
publishing happens on the loop and lookups on Zenoh threads.

Retention: the last :data:`PER_EPISODE` frames of each episode (a retry after a worker's crash, a
republished step) within :data:`MAX_FRAMES` overall, oldest first out. An episode has one step in
flight at a time (the orchestrator waits for the step's ack before it sends the next), so a frame
is only gone when its episode has moved on. Each frame keeps the run token it was published with;
a fetch must carry it (:func:`shared.runtoken.refusal`), so a worker login alone cannot read an
episode's camera.
"""

from __future__ import annotations

import threading
from collections import OrderedDict, deque
from dataclasses import dataclass

from shared import runtoken, topics
from shared.bus import Answer, Bus, IncomingQuery
from shared.errors import InvalidInput, NotFound, Unauthorized

PER_EPISODE = 8
MAX_FRAMES = 64  # ~50 MB of raw 512² frames


@dataclass(frozen=True, slots=True)
class HeldFrame:
    data: bytes
    run_token: str | None


class FrameStore:
    def __init__(self, per_episode: int = PER_EPISODE, max_frames: int = MAX_FRAMES) -> None:
        self.per_episode = per_episode
        self.max_frames = max_frames
        self._frames: OrderedDict[tuple[str, int], HeldFrame] = OrderedDict()  # oldest first
        self._by_episode: dict[str, deque[int]] = {}
        self._lock = threading.Lock()
        self.served = 0
        self.refused = 0

    def __len__(self) -> int:
        return len(self._frames)

    def hold(self, episode_id: str, seq: int, data: bytes, run_token: str | None) -> None:
        with self._lock:
            self._frames[(episode_id, seq)] = HeldFrame(data, run_token)
            seqs = self._by_episode.setdefault(episode_id, deque())
            seqs.append(seq)
            while len(seqs) > self.per_episode:
                self._frames.pop((episode_id, seqs.popleft()), None)
            while len(self._frames) > self.max_frames:
                (ep, old), _ = self._frames.popitem(last=False)
                left = self._by_episode.get(ep)
                if left is not None:
                    if old in left:
                        left.remove(old)
                    if not left:
                        del self._by_episode[ep]

    def fetch(self, episode_id: str, seq: int, run_token: str | None) -> bytes:
        """The frame's bytes; NotFound when no longer held, Unauthorized without its run token."""
        with self._lock:
            held = self._frames.get((episode_id, seq))
        if held is None:
            raise NotFound(f"frame {seq} of episode {episode_id} is no longer held by the simulator")
        why = runtoken.refusal(held.run_token, run_token)
        if why is not None:
            self.refused += 1
            said = "carries no run token" if why == "no_token" else "carries another run's token"
            raise Unauthorized(f"a frame fetch of episode {episode_id} refused: the call {said}")
        self.served += 1
        return held.data

    def answer(self, q: IncomingQuery) -> Answer:
        """The frame queryable's handler (Zenoh thread): the query's payload is the run token."""
        try:
            episode_id, seq = topics.parse_frame(q.key)
        except ValueError as exc:
            raise InvalidInput(str(exc)) from None
        token = q.payload.decode(errors="replace") if q.payload else None
        return Answer(self.fetch(episode_id, seq, token))

    def serve(self, bus: Bus) -> None:
        bus.declare_direct_queryable(topics.frames_all(), self.answer)
