"""Async client of the memory service (one method per endpoint)."""

from __future__ import annotations

from shared.clients.base import ServiceClient
from shared.schemas.decision import ScmLayers
from shared.schemas.detection import DetectionBatch
from shared.schemas.memory import AppliedAck, MemoryEpisodeInit, MemorySummary, SceneGraphView
from shared.schemas.query import Operation, QueryRequest, QueryResult

#: A body serialised by the schema itself (one pass in pydantic-core, not model_dump + json.dumps).
JSON_CONTENT = {"content-type": "application/json"}


def query_params(*, trace: bool) -> dict[str, str] | None:
    """The query endpoint's URL parameters: none for the compact answer the agent reads."""
    return {"trace": "true"} if trace else None


class MemoryClient(ServiceClient):
    service = "memory"

    async def list_episodes(self) -> list[str]:
        resp = await self.request("GET", "/v1/episodes")
        return [str(x) for x in resp.json()]

    async def init_episode(self, episode_id: str, init: MemoryEpisodeInit) -> MemorySummary:
        """Create (or, with the same body, confirm) an episode; ``summary.created`` says which."""
        return await self.call("POST", f"/v1/episodes/{episode_id}", MemorySummary, json=init.json_dict())

    async def delete_episode(self, episode_id: str) -> None:
        await self.request("DELETE", f"/v1/episodes/{episode_id}")

    async def summary(self, episode_id: str) -> MemorySummary:
        return await self.call("GET", f"/v1/episodes/{episode_id}/summary", MemorySummary)

    async def scm_png(self, episode_id: str, size: int | None = None, window_m: float | None = None) -> bytes:
        params: dict[str, float] = {}
        if size is not None:
            params["size"] = size
        if window_m is not None:
            params["window"] = window_m
        resp = await self.request("GET", f"/v1/episodes/{episode_id}/scm.png", params=params)
        return resp.content

    async def scm_layers(self, episode_id: str, cell_m: float | None = None) -> ScmLayers:
        params = {"cell_m": cell_m} if cell_m is not None else None
        return await self.call("GET", f"/v1/episodes/{episode_id}/scm", ScmLayers, params=params)

    async def hsg(self, episode_id: str, *, polygons: bool = False, embeddings: bool = False) -> SceneGraphView:
        params = {"polygons": str(polygons).lower(), "embeddings": str(embeddings).lower()}
        return await self.call("GET", f"/v1/episodes/{episode_id}/hsg", SceneGraphView, params=params)

    async def query(self, episode_id: str, request: QueryRequest, *, trace: bool = False) -> QueryResult:
        """Run a chain; ``trace`` asks for the per-step trace and its text (empty otherwise)."""
        return await self.call(
            "POST",
            f"/v1/episodes/{episode_id}/query",
            QueryResult,
            content=request.to_bytes(),
            headers=JSON_CONTENT,
            params=query_params(trace=trace),
        )

    async def query_chain(
        self, episode_id: str, chain: list[Operation], *, trace: bool = False, **options: object
    ) -> QueryResult:
        """Shorthand: a chain plus QueryRequest options (relax, max_trials, uav_position)."""
        request = QueryRequest.model_validate({"chain": [op.json_dict() for op in chain], **options})
        return await self.query(episode_id, request, trace=trace)

    async def apply_detections(self, batch: DetectionBatch) -> AppliedAck:
        """Apply a batch synchronously (HTTP 200), or have it held as a future step (202, ``buffered``)."""
        return await self.call(
            "POST", f"/v1/episodes/{batch.episode_id}/detections", AppliedAck, json=batch.json_dict()
        )
