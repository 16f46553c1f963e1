"""Client of the reasoner service (``/v1/parse``, ``/v1/plan``, ``/v1/decide``, ``/v1/opchain``)."""

from __future__ import annotations

from typing import Any

from shared.clients.base import ServiceClient
from shared.schemas.decision import Decision, DecisionRequest, OpChainReply, OpChainRequest, TokenUsage
from shared.schemas.instruction import ParsedInstruction, ParseRequest
from shared.schemas.plan import Plan, PlanRequest


class ReasonerClient(ServiceClient):
    service = "reasoner"

    async def __aenter__(self) -> ReasonerClient:
        return self

    async def parse(self, req: ParseRequest, *, timeout: float | None = None) -> ParsedInstruction:
        return await self.call("POST", "/v1/parse", ParsedInstruction, json=req.json_dict(), timeout=timeout)

    async def plan(self, req: PlanRequest, *, timeout: float | None = None) -> Plan:
        return await self.call("POST", "/v1/plan", Plan, json=req.json_dict(), timeout=timeout)

    async def decide(self, req: DecisionRequest, *, timeout: float | None = None) -> Decision:
        return await self.call("POST", "/v1/decide", Decision, json=req.json_dict(), timeout=timeout)

    async def opchain(self, req: OpChainRequest, *, timeout: float | None = None) -> OpChainReply:
        return await self.call("POST", "/v1/opchain", OpChainReply, json=req.json_dict(), timeout=timeout)

    async def usage(self, episode_id: str) -> TokenUsage:
        return await self.call("GET", f"/v1/usage/{episode_id}", TokenUsage)

    async def backends(self) -> dict[str, Any]:
        resp = await self.request("GET", "/v1/backends")
        data = resp.json()
        return data if isinstance(data, dict) else {}
