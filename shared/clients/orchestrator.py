"""Client of the public REST API (used by ``geonav run``, ``e2e``, ``bench nav`` and tests)."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Any

from shared.clients.base import ServiceClient
from shared.schemas import EpisodeAccepted, EpisodePage, EpisodeRequest, EpisodeState, EpisodeView


class OrchestratorClient(ServiceClient):
    service = "orchestrator"

    async def submit(self, request: EpisodeRequest, *, idempotency_key: str | None = None) -> EpisodeAccepted:
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else None
        return await self.call("POST", "/v1/episodes", EpisodeAccepted, json=request.json_dict(), headers=headers)

    async def episode(self, episode_id: str) -> EpisodeView:
        return await self.call("GET", f"/v1/episodes/{episode_id}", EpisodeView)

    async def episodes(
        self, *, status: EpisodeState | None = None, limit: int = 50, cursor: str | None = None
    ) -> EpisodePage:
        params: dict[str, Any] = {"limit": limit}
        if status is not None:
            params["status"] = status.value
        if cursor is not None:
            params["cursor"] = cursor
        return await self.call("GET", "/v1/episodes", EpisodePage, params=params)

    async def cancel(self, episode_id: str) -> dict[str, Any]:
        return dict((await self.request("POST", f"/v1/episodes/{episode_id}/cancel")).json())

    async def trajectory(self, episode_id: str) -> dict[str, Any]:
        return dict((await self.request("GET", f"/v1/episodes/{episode_id}/trajectory")).json())

    async def trace(self, episode_id: str) -> dict[str, Any]:
        return dict((await self.request("GET", f"/v1/episodes/{episode_id}/trace")).json())

    async def scm_png(self, episode_id: str, size: int = 1024) -> bytes:
        return (await self.request("GET", f"/v1/episodes/{episode_id}/scm.png", params={"size": size})).content

    async def hsg(self, episode_id: str) -> dict[str, Any]:
        return dict((await self.request("GET", f"/v1/episodes/{episode_id}/hsg")).json())

    async def maps(self) -> Any:
        return (await self.request("GET", "/v1/maps")).json()

    async def map_episodes(self, map_name: str, *, split: str | None = None, difficulty: str | None = None) -> Any:
        params = {k: v for k, v in (("split", split), ("difficulty", difficulty)) if v}
        return (await self.request("GET", f"/v1/maps/{map_name}/episodes", params=params)).json()

    async def priors(self, map_name: str) -> Any:
        return (await self.request("GET", f"/v1/maps/{map_name}/priors")).json()

    async def orthophoto(self, map_name: str) -> bytes:
        return (await self.request("GET", f"/v1/maps/{map_name}/orthophoto")).content

    async def events(self, episode_id: str, *, after: int = -1) -> AsyncIterator[tuple[int, str, dict[str, Any]]]:
        """Server-sent events of an episode until it ends: (id, event, data)."""
        async with self._http.stream(
            "GET", f"/v1/episodes/{episode_id}/events", params={"after": after}, timeout=None
        ) as resp:
            if resp.status_code >= 400:
                await resp.aread()
                raise self._error(resp)
            ev: dict[str, str] = {}
            async for line in resp.aiter_lines():
                if not line:
                    if "event" in ev:
                        yield int(ev.get("id", "-1")), ev["event"], json.loads(ev.get("data", "{}"))
                        if ev["event"] == "eof":
                            return
                    ev = {}
                elif not line.startswith(":"):
                    key, _, value = line.partition(":")
                    ev[key] = value.lstrip()
