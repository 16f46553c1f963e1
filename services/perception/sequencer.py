"""Per-episode ordering of results: a frame's batch is published only after every frame of the same
episode that arrived before it, so memory sees each episode's steps in order whatever worker
answered first. Order is arrival order (the simulator publishes steps in order); a republished
frame is a new arrival and is processed and published again (memory de-duplicates by step).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

from shared.schemas.detection import DetectionBatch
from shared.schemas.observation import Envelope, ObservationHeader


@dataclass(eq=False)
class FrameJob:
    """One received frame until its batch is published."""

    id: int
    header: ObservationHeader
    envelope: Envelope
    payload: bytes
    labels: tuple[str, ...]
    attempts: int = 0
    last_error: str = ""
    failed_on: set[str] = field(default_factory=set)  # workers whose attempt failed: retries go elsewhere
    refused_by: set[str] = field(default_factory=set)  # workers that called it invalid input (unconfirmed)
    result: DetectionBatch | None = None
    received_at: float = field(default_factory=time.monotonic)

    @property
    def episode_id(self) -> str:
        return self.header.episode_id


class Sequencer:
    def __init__(self) -> None:
        self._episodes: dict[str, deque[FrameJob]] = {}

    def admit(self, job: FrameJob) -> None:
        self._episodes.setdefault(job.episode_id, deque()).append(job)

    def complete(self, job: FrameJob) -> list[FrameJob]:
        """Jobs now publishable in order (``job.result`` must be set)."""
        queue = self._episodes.get(job.episode_id)
        out: list[FrameJob] = []
        while queue and queue[0].result is not None:
            out.append(queue.popleft())
        if queue is not None and not queue:
            del self._episodes[job.episode_id]
        return out

    def waiting(self) -> int:
        return sum(len(q) for q in self._episodes.values())
