"""HTTP routes of the reasoner (``/v1``). Bodies are the shared schemas; errors are the shared tree."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Request

from services.reasoner.service import Reasoner
from shared.schemas.base import EpisodeId
from shared.schemas.decision import Decision, DecisionRequest, OpChainReply, OpChainRequest, TokenUsage
from shared.schemas.instruction import ParsedInstruction, ParseRequest
from shared.schemas.plan import Plan, PlanRequest
from shared.service import ERROR_RESPONSES

router = APIRouter(prefix="/v1", tags=["reasoner"], responses=ERROR_RESPONSES)


async def get_reasoner(request: Request) -> Reasoner:
    reasoner = request.app.state.reasoner
    assert isinstance(reasoner, Reasoner)
    return reasoner


ReasonerDep = Annotated[Reasoner, Depends(get_reasoner)]


@router.post("/parse", response_model=ParsedInstruction)
async def parse(req: ParseRequest, reasoner: ReasonerDep) -> ParsedInstruction:
    """The instruction's target, landmarks (grounded to the given names), relations and op chain."""
    return await reasoner.parse(req)


@router.post("/plan", response_model=Plan)
async def plan(req: PlanRequest, reasoner: ReasonerDep) -> Plan:
    """Ordered sub-goals (Navigate → Search → Localize) for the instruction and landmarks."""
    return await reasoner.plan(req)


@router.post("/decide", response_model=Decision)
async def decide(req: DecisionRequest, reasoner: ReasonerDep) -> Decision:
    """The stage policy's reasoning and up to ``max_actions`` primitive actions (or a waypoint)."""
    return await reasoner.decide(req)


@router.post("/opchain", response_model=OpChainReply)
async def opchain(req: OpChainRequest, reasoner: ReasonerDep) -> OpChainReply:
    """The scene-graph operation chain that selects the target (validated against the query language)."""
    return await reasoner.opchain(req)


@router.get("/usage/{episode_id}", response_model=TokenUsage)
async def usage(episode_id: Annotated[EpisodeId, Path()], reasoner: ReasonerDep) -> TokenUsage:
    """LLM calls and tokens counted for an episode (zero when unknown)."""
    return reasoner.usage(episode_id)


@router.get("/backends")
async def backends(reasoner: ReasonerDep) -> dict[str, Any]:
    """The default backend, those available, the LLM link's state."""
    return reasoner.status()
