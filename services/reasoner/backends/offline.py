"""The offline backend: rule-based parser, planner and stage policies (deterministic, no network).

The work is CPU-bound (milliseconds; seconds once if MiniLM loads) and runs in a worker thread so
the event loop keeps serving ``/health`` and other requests meanwhile.
"""

from __future__ import annotations

import asyncio
from dataclasses import replace

from services.reasoner.backends.base import BACKENDS, ReasonerBackend
from services.reasoner.planner import check_plan, offline_plan
from services.reasoner.policies import POLICIES, PolicyContext
from shared.schemas.decision import Decision, DecisionRequest, OpChainReply, OpChainRequest
from shared.schemas.instruction import ParsedInstruction, ParseRequest
from shared.schemas.plan import Plan, PlanRequest


@BACKENDS.register("offline")
class OfflineBackend(ReasonerBackend):
    name = "offline"

    async def parse(self, req: ParseRequest) -> ParsedInstruction:
        detail = await asyncio.to_thread(self.deps.parser.parse, req.instruction, req.landmarks)
        return detail.parsed

    async def plan(self, req: PlanRequest) -> Plan:
        return await asyncio.to_thread(self._plan, req)

    def _plan(self, req: PlanRequest) -> Plan:
        detail = self.detail(req.instruction, req.landmarks)
        if req.parsed is not None and req.parsed.primary_landmark != detail.parsed.primary_landmark:
            # The caller's parse (maybe an LLM's) decides the anchor; the side is only kept if it agrees.
            anchors = tuple(n for n in req.parsed.landmarks if n != req.parsed.primary_landmark)
            detail = replace(detail, parsed=req.parsed, primary_side=None, primary_relation=None, anchors=anchors)
        plan = offline_plan(detail)
        names = [lm.name for lm in req.landmarks]
        if not names:  # plain names from the parse: nothing to check them against
            return plan
        return check_plan(plan, names)

    async def decide(self, req: DecisionRequest) -> Decision:
        return await asyncio.to_thread(self._decide, req)

    def _decide(self, req: DecisionRequest) -> Decision:
        detail = self.detail(req.instruction, req.landmarks)
        ctx = PolicyContext(self.deps.settings, detail)
        decision = POLICIES.get(req.stage.value)().decide(req, ctx)
        return decision.model_copy(update={"backend": self.name})

    async def opchain(self, req: OpChainRequest) -> OpChainReply:
        detail = await asyncio.to_thread(self.deps.parser.parse, req.instruction, req.landmarks)
        chain = detail.op_chain
        return OpChainReply(chain=chain, backend=self.name)
