"""Per-episode event history and live fan-out for server-sent events.

A running episode's events live here (and are flushed to the store in batches); subscribers get
every new event through a bounded queue. When the episode ends, the hub sends ``None`` to close
the streams and forgets the history (the store has it).
"""

from __future__ import annotations

import asyncio
from collections import defaultdict
from typing import Any

from services.orchestrator.storage import EpisodeStore, Event

FLUSH_EVERY = 20


class EventHub:
    def __init__(self, store: EpisodeStore, owner: str | None = None) -> None:
        self._store = store
        self._owner = owner  # writes are fenced to the runs this replica holds
        self._history: dict[str, list[Event]] = {}
        self._unflushed: dict[str, list[Event]] = defaultdict(list)
        self._subs: dict[str, set[asyncio.Queue[Event | None]]] = defaultdict(set)

    def open(self, episode_id: str) -> None:
        self._history[episode_id] = []
        self._unflushed.pop(episode_id, None)

    def emit(self, episode_id: str, kind: str, data: dict[str, Any]) -> Event:
        history = self._history.setdefault(episode_id, [])
        event = Event(len(history), kind, data)
        history.append(event)
        pending = self._unflushed[episode_id]
        pending.append(event)
        if len(pending) >= FLUSH_EVERY:
            self.flush(episode_id)
        for q in list(self._subs.get(episode_id, ())):
            if q.full():  # a slow reader loses its oldest event rather than stalling the runner
                q.get_nowait()
            q.put_nowait(event)
        return event

    def flush(self, episode_id: str) -> None:
        pending = self._unflushed.pop(episode_id, [])
        self._store.append_events(episode_id, pending, owner=self._owner)

    def close(self, episode_id: str) -> None:
        self.flush(episode_id)
        self._history.pop(episode_id, None)
        self._end_streams(episode_id)

    def discard(self, episode_id: str) -> None:
        """Forget a run another replica took over, unflushed events included (they are not its)."""
        self._unflushed.pop(episode_id, None)
        self._history.pop(episode_id, None)
        self._end_streams(episode_id)

    def _end_streams(self, episode_id: str) -> None:
        """Tell every subscriber the run is over here (a full queue gives up its oldest event)."""
        for q in self._subs.pop(episode_id, set()):
            if q.full():
                q.get_nowait()
            q.put_nowait(None)

    def is_live(self, episode_id: str) -> bool:
        return episode_id in self._history

    def history(self, episode_id: str, after: int = -1) -> list[Event]:
        if episode_id in self._history:
            return [e for e in self._history[episode_id] if e.seq > after]
        return self._store.events(episode_id, after=after)

    def subscribe(self, episode_id: str) -> asyncio.Queue[Event | None]:
        q: asyncio.Queue[Event | None] = asyncio.Queue(1024)
        self._subs[episode_id].add(q)
        return q

    def unsubscribe(self, episode_id: str, q: asyncio.Queue[Event | None]) -> None:
        self._subs.get(episode_id, set()).discard(q)
