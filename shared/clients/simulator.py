"""Clients of the simulator: HTTP (every endpoint) and the Zenoh hot path (step, republish).

::

    async with SimulatorClient("http://127.0.0.1:8101") as sim:
        info = await sim.create_episode(SimEpisodeCreate(dataset_episode="synthetic_block_0:12:0"))
        result = await sim.step(info.episode_id, Action.NORTH)
        metrics = await sim.metrics(info.episode_id)

    bus_sim = SimulatorBusClient(bus)          # the orchestrator's per-step path (about 5× faster)
    result = await bus_sim.step(episode_id, Action.EAST)

``StepResult.evaluation.distance_to_goal`` is for the evaluator and logs only; an agent must not read it.
"""

from __future__ import annotations

import json
from typing import Any
from urllib.parse import quote

from pydantic import ValidationError

from shared import topics
from shared.bus import Bus
from shared.clients.base import ServiceClient
from shared.errors import (
    BusTimeout,
    Conflict,
    GeoNavError,
    InvalidInput,
    NotFound,
    TooManyRequests,
    Unavailable,
    UpstreamError,
)
from shared.schemas.actions import Action
from shared.schemas.episode import (
    EpisodeList,
    EpisodeMetrics,
    MapList,
    RepublishCall,
    SimEpisodeCheck,
    SimEpisodeCreate,
    SimEpisodeInfo,
    StepCall,
    StepRequest,
    StepResult,
)
from shared.schemas.priors import GeoPriors
from shared.schemas.vocab import Difficulty, Split


def _seg(value: str) -> str:
    """One URL path segment (a map name or an episode id), escaped."""
    return quote(value, safe="")


class SimulatorClient(ServiceClient):
    service = "simulator"

    async def __aenter__(self) -> SimulatorClient:
        return self

    async def maps(self) -> MapList:
        return await self.call("GET", "/v1/maps", MapList)

    async def episodes(
        self,
        map_name: str,
        *,
        split: Split | None = None,
        difficulty: Difficulty | None = None,
        limit: int = 1000,
        offset: int = 0,
    ) -> EpisodeList:
        params: dict[str, Any] = {"limit": limit, "offset": offset}
        if split is not None:
            params["split"] = split.value
        if difficulty is not None:
            params["difficulty"] = difficulty.value
        return await self.call("GET", f"/v1/maps/{_seg(map_name)}/episodes", EpisodeList, params=params)

    async def priors(self, map_name: str) -> GeoPriors:
        return await self.call("GET", f"/v1/maps/{_seg(map_name)}/priors", GeoPriors)

    async def orthophoto(self, map_name: str) -> bytes:
        """The map's orthophoto as PNG bytes."""
        resp = await self.request("GET", f"/v1/maps/{_seg(map_name)}/orthophoto", timeout=60.0)
        return resp.content

    async def create_episode(self, req: SimEpisodeCreate) -> SimEpisodeInfo:
        return await self.call("POST", "/v1/episodes", SimEpisodeInfo, json=req.json_dict())

    async def check_episode(self, req: SimEpisodeCreate) -> SimEpisodeCheck:
        """Where ``req`` would start, creating nothing (NotFound / InvalidInput as create would raise)."""
        return await self.call("POST", "/v1/episodes/check", SimEpisodeCheck, json=req.json_dict())

    async def episode(self, episode_id: str) -> SimEpisodeInfo:
        return await self.call("GET", f"/v1/episodes/{_seg(episode_id)}", SimEpisodeInfo)

    async def step(self, episode_id: str, action: Action | str) -> StepResult:
        body = StepRequest(action=Action(action)).json_dict()
        return await self.call("POST", f"/v1/episodes/{_seg(episode_id)}/step", StepResult, json=body)

    async def frame(self, episode_id: str, fmt: str = "png") -> bytes:
        """The current frame as ``png`` or ``jpeg`` bytes."""
        resp = await self.request("GET", f"/v1/episodes/{_seg(episode_id)}/frame", params={"format": fmt})
        return resp.content

    async def metrics(self, episode_id: str) -> EpisodeMetrics:
        return await self.call("GET", f"/v1/episodes/{_seg(episode_id)}/metrics", EpisodeMetrics)

    async def delete_episode(self, episode_id: str) -> None:
        await self.request("DELETE", f"/v1/episodes/{_seg(episode_id)}")


_BY_CODE: dict[str, type[GeoNavError]] = {
    "not_found": NotFound,
    "conflict": Conflict,
    "invalid_input": InvalidInput,
    "unavailable": Unavailable,
    "too_many_requests": TooManyRequests,
}


class SimulatorBusClient:
    """Step and republish through the simulator's Zenoh queryables (no HTTP on the hot path)."""

    def __init__(self, bus: Bus, *, timeout: float = 5.0) -> None:
        self.bus = bus
        self.timeout = timeout

    async def step(self, episode_id: str, action: Action | str) -> StepResult:
        call = StepCall(episode_id=episode_id, action=Action(action))
        return await self._ask(topics.sim_step_rpc(), call.to_bytes())

    async def republish(self, episode_id: str) -> StepResult:
        """Ask the simulator to publish the current observation again (a lost frame)."""
        return await self._ask(topics.sim_republish_rpc(), RepublishCall(episode_id=episode_id).to_bytes())

    async def _ask(self, key: str, payload: bytes) -> StepResult:
        # Every replica is asked; only an episode's owner answers (the others stay silent), so the
        # first ok reply is the answer and a dead replica the router still knows does not hold the call.
        replies = await self.bus.get(key, payload=payload, timeout=self.timeout, fan_out=True, first_ok=True)
        if not replies:
            raise BusTimeout(f"no simulator answered {key} within {self.timeout:.1f}s")
        reply = replies[0]
        if not reply.ok:
            raise _error(reply.payload)
        try:
            return StepResult.from_bytes(reply.payload)
        except ValidationError as exc:
            raise UpstreamError(f"simulator answered {key} with an invalid StepResult") from exc


def _error(payload: bytes) -> GeoNavError:
    try:
        body = json.loads(payload)
        code, message = str(body.get("code", "")), str(body.get("message", ""))
    except (ValueError, AttributeError):
        code, message = "", payload[:300].decode(errors="replace")
    if code == "too_many_requests":
        return TooManyRequests(f"simulator: {message}")
    return _BY_CODE.get(code, UpstreamError)(f"simulator: {message}")
