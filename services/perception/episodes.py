"""Per-episode label configs (``PUT/DELETE /v1/episodes/{id}``), bounded in number."""

from __future__ import annotations

from collections import OrderedDict

from services.perception.phrases import DEFAULT_LABELS
from shared.errors import NotFound, TooManyRequests
from shared.schemas.detection import PerceptionEpisodeConfig


class EpisodeConfigs:
    def __init__(self, max_episodes: int) -> None:
        self.max_episodes = max_episodes
        self._configs: OrderedDict[str, PerceptionEpisodeConfig] = OrderedDict()

    def put(self, episode_id: str, config: PerceptionEpisodeConfig) -> None:
        if episode_id not in self._configs and len(self._configs) >= self.max_episodes:
            raise TooManyRequests(
                f"{self.max_episodes} episode configs are held; DELETE finished episodes first", retry_after=5.0
            )
        self._configs[episode_id] = config

    def get(self, episode_id: str) -> PerceptionEpisodeConfig:
        try:
            return self._configs[episode_id]
        except KeyError:
            raise NotFound(f"no perception config for episode {episode_id!r}") from None

    def delete(self, episode_id: str) -> None:
        if self._configs.pop(episode_id, None) is None:
            raise NotFound(f"no perception config for episode {episode_id!r}")

    def labels_for(self, episode_id: str) -> tuple[str, ...]:
        """The episode's labels, or every class when it has none configured."""
        config = self._configs.get(episode_id)
        if config is None or not config.labels:
            return DEFAULT_LABELS
        return tuple(dict.fromkeys(label.strip() for label in config.labels if label.strip())) or DEFAULT_LABELS

    def __len__(self) -> int:
        return len(self._configs)
