"""Client of the perception service (dispatcher): per-episode labels, workers, readiness."""

from __future__ import annotations

from pydantic import ValidationError

from shared.clients.base import ServiceClient
from shared.errors import InvalidInput, NotFound, Unavailable
from shared.schemas.detection import PerceptionEpisodeConfig, WorkersView


class PerceptionClient(ServiceClient):
    service = "perception"

    async def set_episode(self, episode_id: str, labels: list[str]) -> PerceptionEpisodeConfig:
        """The labels perception looks for in this episode's frames (the instruction's phrases)."""
        try:
            body = PerceptionEpisodeConfig(labels=labels).json_dict()
        except ValidationError as exc:
            raise InvalidInput(f"bad perception labels: {exc.errors()[0]['msg']}") from None
        return await self.call("PUT", f"/v1/episodes/{episode_id}", PerceptionEpisodeConfig, json=body)

    async def episode(self, episode_id: str) -> PerceptionEpisodeConfig:
        return await self.call("GET", f"/v1/episodes/{episode_id}", PerceptionEpisodeConfig)

    async def clear_episode(self, episode_id: str, *, missing_ok: bool = True) -> None:
        """Forget the episode's labels (a missing config is fine unless ``missing_ok`` is False)."""
        try:
            await self.request("DELETE", f"/v1/episodes/{episode_id}")
        except NotFound:
            if not missing_ok:
                raise

    async def workers(self) -> WorkersView:
        return await self.call("GET", "/v1/workers", WorkersView)

    async def ready(self) -> bool:
        """True when ``/health`` is 200 (at least one worker alive)."""
        try:
            await self.request("GET", "/health")
        except Unavailable:
            return False
        return True
