"""The LLM backend: the same four answers from an OpenAI-compatible chat model, checked, with fallback.

Every reply is validated twice: against the reply schema (:mod:`services.reasoner.llm.replies`) and
against the request (a waypoint inside the map, a plan in stage order ending in Localize with known
landmarks, an operation chain that binds). A reply that fails is retried within the client's bounds;
when the client gives up — or its breaker is open, or no LLM is configured — the offline backend
answers and ``fallback`` says why. The parse has no ``fallback`` field: the offline parse is
returned and the metric ``reasoner_fallbacks_total{endpoint="parse"}`` counts it.
"""

from __future__ import annotations

import asyncio
import logging
import math
from typing import Any

from services.reasoner.backends.base import BACKENDS, BackendDeps, ReasonerBackend
from services.reasoner.backends.offline import OfflineBackend
from services.reasoner.llm import prompts
from services.reasoner.llm.client import ChatClient, LlmError
from services.reasoner.llm.replies import ChainReply, DecisionReply, ParseReply, PlanReply, Reply
from services.reasoner.opchain import ChainSpec, build_chain, validate
from services.reasoner.parsing import ParseDetail
from services.reasoner.parsing.landmarks import LandmarkGrounder
from services.reasoner.planner import check_plan
from services.reasoner.policies.moves import hold_course, moves_toward
from shared.errors import InvalidInput
from shared.schemas.decision import Decision, DecisionRequest, OpChainReply, OpChainRequest, TokenUsage
from shared.schemas.instruction import ParsedInstruction, ParseRequest, Surrounding, TargetSpec
from shared.schemas.plan import Plan, PlanRequest, SubGoal
from shared.schemas.query import Operation
from shared.schemas.vocab import Strategy

log = logging.getLogger("geonav.reasoner.llm")

NOT_CONFIGURED = "no LLM configured (set GEONAV_REASONER_LLM_BASE_URL)"


@BACKENDS.register("llm")
class LlmBackend(ReasonerBackend):
    name = "llm"

    def __init__(self, deps: BackendDeps) -> None:
        super().__init__(deps)
        self.offline = OfflineBackend(deps)
        s = deps.settings
        self.client: ChatClient | None = None
        if s.llm_base_url:
            self.client = ChatClient(
                s, transport=deps.transport, on_call=lambda outcome: deps.metrics.llm_calls.labels(outcome).inc()
            )

    @property
    def version(self) -> str:
        return self.deps.settings.prompt_version

    async def aclose(self) -> None:
        if self.client is not None:
            await self.client.aclose()

    def status(self) -> dict[str, Any]:
        if self.client is None:
            return {"configured": False}
        return {
            "configured": True,
            "model": self.deps.settings.llm_model,
            "breaker": self.client.breaker.state.value,
            "structured_output": self.client.structured,
        }

    async def _ask(
        self,
        endpoint: str,
        messages: list[dict[str, Any]],
        reply: type[Reply],
        check: Any,
        episode_id: str | None,
    ) -> tuple[Any, TokenUsage, str | None]:
        """(validated reply or None, usage, why not)."""
        if self.client is None:
            value, usage, reason = None, TokenUsage(), NOT_CONFIGURED
        else:
            try:
                result = await self.client.complete(messages, reply, endpoint, check=check)
                value, usage, reason = result.value, result.usage, None
            except LlmError as exc:
                value, usage, reason = None, exc.usage, exc.reason
        self.deps.episodes.add_usage(episode_id, usage)
        self.deps.metrics.tokens(usage)
        if reason is not None:
            self.deps.metrics.fallbacks.labels(endpoint).inc()
            log.warning("%s: offline backend answers: %s", endpoint, reason)
        return value, usage, reason

    # --- parse ------------------------------------------------------------------------------

    async def parse(self, req: ParseRequest) -> ParsedInstruction:
        detail = await asyncio.to_thread(self.deps.parser.parse, req.instruction, req.landmarks)
        grounder = self.deps.parser.grounder(req.landmarks)
        messages = prompts.parse_messages(req.instruction, req.landmarks, detail, self.version)
        value, _, _ = await self._ask("parse", messages, ParseReply, None, req.episode_id)
        if value is None:
            return detail.parsed
        return merge_parse(value, detail, grounder)

    # --- plan -------------------------------------------------------------------------------

    async def plan(self, req: PlanRequest) -> Plan:
        detail = await asyncio.to_thread(self.detail, req.instruction, req.landmarks)
        names = [lm.name for lm in req.landmarks]

        def to_plan(r: PlanReply) -> Plan:
            goals = [
                SubGoal(goal=g.goal, desired_state=g.desired_state, strategy=g.strategy, landmark=g.landmark)
                for g in r.sub_goals
            ]
            plan = Plan(summary=r.summary, sub_goals=goals, backend=self.name)
            try:
                return check_plan(plan, names)
            except InvalidInput as exc:
                raise ValueError(exc.message) from None

        shown = detail if req.parsed is None else _with_parsed(detail, req.parsed)
        messages = prompts.plan_messages(req.instruction, req.landmarks, shown, self.version)
        value, _, reason = await self._ask("plan", messages, PlanReply, to_plan, req.episode_id)
        if value is None:
            plan = await self.offline.plan(req)
            return plan.model_copy(update={"fallback": f"llm: {reason}"[:500]})
        return to_plan(value)

    # --- decide -----------------------------------------------------------------------------

    async def decide(self, req: DecisionRequest) -> Decision:
        if req.stage is Strategy.LOCALIZE:
            offline = await self.offline.decide(req)
            names = [lm.name for lm in req.landmarks]
            reply = await self.opchain(
                OpChainRequest(
                    instruction=req.instruction, landmarks=names, backend=self.name, episode_id=req.episode_id
                )
            )
            return offline.model_copy(
                update={
                    "op_chain": reply.chain,
                    "backend": reply.backend,
                    "fallback": reply.fallback,
                    "usage": reply.usage,
                }
            )
        bounds = req.map_bounds.to_bounds()

        def check(r: DecisionReply) -> None:
            if r.waypoint is not None:
                wx, wy = r.waypoint
                if not (math.isfinite(wx) and math.isfinite(wy) and bounds.contains(wx, wy)):
                    raise ValueError("waypoint outside the map")
            if not r.actions and r.waypoint is None and not r.stage_done:
                raise ValueError("no actions, no waypoint and the stage is not done")

        stage = req.stage.value.lower()
        messages = prompts.decision_messages(req, stage, self.version, camera=self.deps.settings.llm_send_camera)
        value, usage, reason = await self._ask("decide", messages, DecisionReply, check, req.episode_id)
        if value is None:
            d = await self.offline.decide(req)
            return d.model_copy(update={"fallback": f"llm: {reason}"[:500], "usage": usage})
        r: DecisionReply = value
        actions = list(r.actions)[: req.max_actions]
        waypoint = (r.waypoint[0], r.waypoint[1]) if r.waypoint is not None else None
        if not actions and waypoint is not None and not r.stage_done:
            actions = moves_toward(req.pose.x, req.pose.y, *waypoint, limit=req.max_actions, bounds=bounds)
        elif not r.stage_done:
            actions = hold_course(req.pose.x, req.pose.y, actions, limit=req.max_actions, bounds=bounds)
        return Decision(
            reasoning=r.reasoning[:4000],
            actions=actions,
            waypoint=waypoint,
            stage_done=r.stage_done,
            backend=self.name,
            usage=usage,
        )

    # --- op chain ---------------------------------------------------------------------------

    async def opchain(self, req: OpChainRequest) -> OpChainReply:
        detail = await asyncio.to_thread(self.deps.parser.parse, req.instruction, req.landmarks)

        def to_chain(r: ChainReply) -> list[Operation]:
            return validate([Operation(method=o.method, args=list(o.args)) for o in r.chain])

        messages = prompts.chain_messages(req.instruction, req.landmarks, detail, self.version)
        value, usage, reason = await self._ask("opchain", messages, ChainReply, to_chain, req.episode_id)
        if value is None:
            return OpChainReply(chain=detail.op_chain, backend="offline", fallback=f"llm: {reason}"[:500], usage=usage)
        return OpChainReply(chain=to_chain(value), backend=self.name, usage=usage)


def _with_parsed(detail: ParseDetail, parsed: ParsedInstruction) -> ParseDetail:
    from dataclasses import replace

    return replace(detail, parsed=parsed)


def merge_parse(r: ParseReply, detail: ParseDetail, grounder: LandmarkGrounder) -> ParsedInstruction:
    """An LLM parse made safe: landmarks grounded to the given names (others dropped), the primary one
    of them, the chain rebuilt by the offline generator (so it always binds)."""
    names: list[str] = []
    for raw in r.landmarks:
        name = grounder.resolve(raw)
        if name is not None and name not in names:
            names.append(name)
    primary = grounder.resolve(r.primary_landmark) if r.primary_landmark else None
    if primary is not None and primary not in names:
        names.insert(0, primary)
    same_class = r.target_class is detail.parsed.target.object_class
    attrs = dict(detail.parsed.target.attributes) if same_class else {}
    surroundings = [
        Surrounding(object_class=s.object_class, colors=s.colors, relation=s.relation) for s in r.surroundings
    ]
    spec = ChainSpec(
        target_class=r.target_class,
        target_colors=tuple(r.target_colors),
        roof_colors=detail.roof_colors if same_class else (),
        primary=primary,
        primary_relation=detail.primary_relation if primary == detail.parsed.primary_landmark else None,
        primary_side=detail.primary_side if primary == detail.parsed.primary_landmark else None,
        neighbours=tuple(
            (s.relation, s.object_class, s.colors[0] if s.colors else None) for s in surroundings if s.relation
        ),
        ordinal=detail.ordinal,
    )
    return ParsedInstruction(
        target=TargetSpec(object_class=r.target_class, colors=list(dict.fromkeys(r.target_colors)), attributes=attrs),
        landmarks=names,
        primary_landmark=primary,
        surroundings=surroundings,
        relations=list(dict.fromkeys(r.relations)),
        op_chain=build_chain(spec),
    )
