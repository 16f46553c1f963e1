"""Per-episode state of the reasoner: the LLM usage counted to each episode.

Decisions themselves are stateless: everything they depend on comes in the request (Search's
coverage from the stage's flown trail), so a retried request, a re-run episode, another replica or a
restarted reasoner decides the same. Usage is bounded (least recently used episodes are forgotten)
and per replica.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field

from shared.schemas.decision import TokenUsage


@dataclass
class EpisodeState:
    usage: TokenUsage = field(default_factory=TokenUsage)


class EpisodeStore:
    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._items: OrderedDict[str, EpisodeState] = OrderedDict()
        self._lock = threading.Lock()  # policies run in worker threads

    def get(self, episode_id: str) -> EpisodeState:
        with self._lock:
            state = self._items.get(episode_id)
            if state is None:
                state = EpisodeState()
                self._items[episode_id] = state
                while len(self._items) > self.capacity:
                    self._items.popitem(last=False)
            else:
                self._items.move_to_end(episode_id)
            return state

    def peek(self, episode_id: str) -> EpisodeState | None:
        with self._lock:
            return self._items.get(episode_id)

    def add_usage(self, episode_id: str | None, usage: TokenUsage) -> None:
        if episode_id is None or usage.calls == 0:
            return
        state = self.get(episode_id)
        with self._lock:
            u = state.usage
            u.calls += usage.calls
            u.prompt_tokens += usage.prompt_tokens
            u.completion_tokens += usage.completion_tokens

    def __len__(self) -> int:
        return len(self._items)
