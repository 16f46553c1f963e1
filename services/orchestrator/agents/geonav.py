"""The GeoNav agent (paper Algorithm 1): plan, then Navigate → Search → Localize.

The reasoner is asked for a decision when the action queue runs out — every ``decision_interval``
steps, since a decision carries up to that many actions — and at every stage change. Stage switches
follow the paper's appendix A: Navigate ends within 50 m of the sub-goal's landmark region (or when
the policy says its desired state holds, or its step budget is spent); Search ends on the policy's
coverage/candidate judgement or its budget; Localize runs the operation chain on the HSG and a
deterministic controller flies to the chosen node and stops. Ablations remove the SCM (no map to the
reasoner), the HSG (Localize picks the best detection near the landmark) or the MNS (a single
Navigate stage, then an immediate query).
"""

from __future__ import annotations

import asyncio
import base64
import logging
import math
import time
from typing import Any

from services.orchestrator.agents.base import AGENTS, Agent
from services.orchestrator.control import path_to, steps_needed
from services.orchestrator.runner.context import EpisodeContext
from shared.errors import GeoNavError
from shared.geometry import Pose4D, compass8, compass_bearing_deg, footprint
from shared.schemas import (
    Ablation,
    Action,
    Decision,
    DecisionRequest,
    Landmark,
    LandmarkCategory,
    ObjectClass,
    OpChainRequest,
    OpMethod,
    ParsedInstruction,
    ParseRequest,
    PlanRequest,
    QueryRequest,
    Rationale,
    ScmLayers,
    Strategy,
    SubGoal,
)
from shared.schemas.query import resolve_class

log = logging.getLogger("geonav.orchestrator.geonav")

OFFLINE = "offline"
MAX_REDECIDE = 6  # decisions in one step before the agent gives up and stops (a reasoner that never acts)


class ReasonerUnavailable(GeoNavError):
    code = "reasoner_unavailable"


@AGENTS.register("geonav")
class GeoNavAgent(Agent):
    def __init__(self, ctx: EpisodeContext) -> None:
        super().__init__(ctx)
        self.parsed: ParsedInstruction | None = None
        self.goals: list[SubGoal] = []
        self.index = 0
        self.queue: list[Action] = []
        self.since_decision = 0
        self.stage_start = 0
        self.localizing = False
        self.degraded = False  # the reasoner service is gone: deterministic fallback for the rest
        self.flown: list[Pose4D] = []  # the pose at each step, start included (sent as a stage's trail)
        self._default_backend: str | None = None

    # --- set-up ---------------------------------------------------------------------------------

    @property
    def backend(self) -> str | None:
        """The episode's reasoner backend: the one it names, else the reasoner's default (set in begin)."""
        return self.ctx.request.reasoner_backend or self._default_backend

    @property
    def uses_llm(self) -> bool:
        return self.backend not in (None, OFFLINE)

    async def begin(self) -> list[str]:
        ctx = self.ctx
        if ctx.request.reasoner_backend is None:
            self._default_backend = await ctx.backends.reasoner_default_backend()
        names = [lm.name for lm in ctx.priors.landmarks]
        self.parsed = await ctx.backends.parse(
            ParseRequest(instruction=ctx.info.instruction, landmarks=names, backend=self.backend)
        )
        plan = await ctx.backends.plan(
            PlanRequest(
                instruction=ctx.info.instruction,
                landmarks=self._mentioned(),
                parsed=self.parsed,
                backend=self.backend,
            )
        )
        self.goals = self._apply_ablations(plan.sub_goals)
        if plan.fallback:
            ctx.usage.fallbacks += 1
        ctx.emit(
            "plan",
            {
                "summary": plan.summary,
                "sub_goals": [g.json_dict() for g in self.goals],
                "parsed": self.parsed.json_dict(),
                "backend": plan.backend,
                "fallback": plan.fallback,
            },
        )
        self._enter(0, "plan")
        return self._labels()

    def _mentioned(self) -> list[Landmark]:
        assert self.parsed is not None
        out = [lm for name in self.parsed.landmarks if (lm := self.ctx.landmark(name)) is not None]
        return out[:64]

    def _primary(self) -> Landmark | None:
        assert self.parsed is not None
        name = self.parsed.primary_landmark or (self.parsed.landmarks[0] if self.parsed.landmarks else None)
        return self.ctx.landmark(name)

    def _apply_ablations(self, goals: list[SubGoal]) -> list[SubGoal]:
        if not self.ctx.has(Ablation.NO_MNS):
            return goals
        primary = self._primary()
        single = SubGoal(
            goal="Fly to the target described by the instruction",
            desired_state="Over the target",
            strategy=Strategy.NAVIGATE,
            landmark=primary.name if primary else None,
        )
        return [single, SubGoal(goal="Stop at the best match", strategy=Strategy.LOCALIZE)]

    def _labels(self) -> list[str]:
        assert self.parsed is not None
        t = self.parsed.target
        words = {ObjectClass.VAN_TRUCK: "van", ObjectClass.PARKING_LOT: "parking lot", ObjectClass.GROUND: "grass"}
        word = words.get(t.object_class, t.object_class.value.replace("_", " "))
        labels = [" ".join([*(c.value.replace("_", " ") for c in t.colors), word]).strip()]
        for s in self.parsed.surroundings:
            labels.append(" ".join([*(c.value.replace("_", " ") for c in s.colors), s.object_class.value]).strip())
        labels += ["car", "building", "parking lot", "road"]
        return list(dict.fromkeys(labels))

    # --- the step loop --------------------------------------------------------------------------

    @property
    def current(self) -> SubGoal | None:
        return self.goals[self.index] if self.index < len(self.goals) else None

    @property
    def stage_steps(self) -> int:
        return self.ctx.step - self.stage_start

    async def next_action(self) -> Action:
        while len(self.flown) <= self.ctx.step:
            self.flown.append(self.ctx.pose)
        for _ in range(MAX_REDECIDE):
            if self.queue:
                self.since_decision += 1
                return self.queue.pop(0)
            await self._decide()
        log.warning("%s: no actions after %d decisions; stopping", self.ctx.episode_id, MAX_REDECIDE)
        return Action.STOP

    def _enter(self, index: int, reason: str) -> None:
        previous = self.current.strategy if self.current else None
        self.index = index
        self.stage_start = self.ctx.step
        self.queue = []
        self.since_decision = 0
        now = self.current.strategy if self.current else None
        self.ctx.stage = now
        self.ctx.emit("stage", {"from": previous, "to": now, "step": self.ctx.step, "reason": reason})

    def _advance(self, reason: str) -> None:
        nxt = self.index + 1
        if nxt >= len(self.goals) or self.current is None:
            self.goals.append(SubGoal(goal="Localize the target", strategy=Strategy.LOCALIZE))
            nxt = len(self.goals) - 1
        self._enter(nxt, reason)

    def _must_localize(self) -> bool:
        """Too few steps left to keep exploring: go for the target now."""
        lm = self._primary()
        p = self.ctx.pose
        need = steps_needed(p.x, p.y, lm.center.x, lm.center.y) if lm else 0
        return self.ctx.steps_left <= self.ctx.settings.localize_reserve + min(need, 40)

    async def _decide(self) -> None:
        goal = self.current
        if goal is None or goal.strategy is Strategy.LOCALIZE or self.localizing:
            await self._localize()
        elif goal.strategy is Strategy.NAVIGATE:
            await self._navigate(goal)
        else:
            await self._search(goal)

    # --- Navigate -------------------------------------------------------------------------------

    async def _navigate(self, goal: SubGoal) -> None:
        ctx = self.ctx
        lm = ctx.landmark(goal.landmark) or self._primary()
        if lm is None:
            self._advance("no landmark to navigate to")
            return
        d = ctx.distance_to(lm)
        # The paper's switch (within 50 m of the landmark region) applies as is to compact landmarks;
        # for a road the policy judges it on the stretch the text is about (a 400 m road is "near"
        # from almost anywhere), so only its stage_done ends Navigate there.
        if lm.category is not LandmarkCategory.ROAD and d <= ctx.settings.navigate_radius_m:
            self._advance(f"within {ctx.settings.navigate_radius_m:.0f} m of {lm.name} ({d:.0f} m)")
            return
        if self.stage_steps >= ctx.settings.navigate_budget or self._must_localize():
            self._advance("navigate budget spent")
            return
        decision = await self._ask(Strategy.NAVIGATE, goal, self._nav_rationale(lm, d), need_layers=False)
        if decision.stage_done:  # as in Search: a done stage ends now (its last moves, if any, are not flown)
            self._advance("reasoner: desired state reached")
            return
        self._take(decision)

    def _nav_rationale(self, lm: Landmark, d: float) -> Rationale:
        p = self.ctx.pose
        c = lm.center
        return Rationale(
            landmark=lm.name,
            distance_m=round(d, 1),
            bearing_deg=round(compass_bearing_deg((p.x, p.y), (c.x, c.y)), 1),
            compass=compass8(c.x - p.x, c.y - p.y),
            inside_landmark=d == 0.0,
            text=f"{lm.name} is {d:.0f} m {compass8(c.x - p.x, c.y - p.y)} of you",
        )

    # --- Search ---------------------------------------------------------------------------------

    async def _search(self, goal: SubGoal) -> None:
        ctx = self.ctx
        if self.stage_steps >= ctx.settings.search_budget or self._must_localize():
            self._advance("search budget spent")
            return
        lm = ctx.landmark(goal.landmark) or self._primary()
        p = ctx.pose
        corners = footprint(p, ctx.ground_level)
        xs, ys = [c.x for c in corners], [c.y for c in corners]
        rationale = Rationale(
            landmark=lm.name if lm else None,
            distance_m=round(ctx.distance_to(lm), 1) if lm else None,
            view_field=[(min(xs), min(ys)), (max(xs), max(ys))],
            text="explore the unexplored surroundings of the landmark",
        )
        decision = await self._ask(Strategy.SEARCH, goal, rationale, need_layers=True)
        if decision.stage_done:
            self._advance(f"reasoner: {decision.reasoning[:120] or 'search complete'}")
            return
        if not decision.actions:
            self._advance("reasoner returned no search actions")
            return
        if await self._confident_candidate(decision):
            return
        self._take(decision)

    async def _confident_candidate(self, decision: Decision) -> bool:
        """The paper's "confident candidate" switch: the memory's scored answer is an object it is
        sure of (``match_confidence``: it meets the chain and stands clear of the runner-up);
        otherwise Search keeps looking while its budget lasts."""
        ctx = self.ctx
        assert self.parsed is not None
        counts = any(op.method is OpMethod.SELECT_ORDINAL for op in self.parsed.op_chain)
        need = ctx.settings.strict_match_min_coverage_ordinal if counts else ctx.settings.strict_match_min_coverage
        if ctx.has(Ablation.NO_HSG) or decision.coverage is None or decision.coverage < need:
            return False
        result = await ctx.backends.query(
            ctx.episode_id,
            QueryRequest(chain=self.parsed.op_chain, relax=True, uav_position=(ctx.pose.x, ctx.pose.y)),
        )
        if not (result.found and result.node_layer == "object"):
            return False
        if result.match_confidence < ctx.settings.search_stop_confidence:
            return False
        self._advance(
            f"confident candidate: {result.node_id} (confidence {result.match_confidence:.2f}, "
            f"runner-up {result.runner_up}; {decision.coverage:.0%} seen)"
        )
        return True

    # --- Localize -------------------------------------------------------------------------------

    async def _localize(self) -> None:
        ctx = self.ctx
        self.localizing = True
        target, detail = await self._locate()
        p = ctx.pose
        self.queue = path_to(p.x, p.y, target[0], target[1], limit=max(1, ctx.steps_left), bounds=ctx.bounds)
        ctx.emit(
            "decision",
            {
                "stage": Strategy.LOCALIZE.value,
                "step": ctx.step,
                "target": [round(target[0], 2), round(target[1], 2)],
                "actions": [a.value for a in self.queue],
                **detail,
            },
        )

    async def _locate(self) -> tuple[tuple[float, float], dict[str, Any]]:
        ctx = self.ctx
        assert self.parsed is not None
        if ctx.has(Ablation.NO_HSG):
            return await self._best_detection()
        chain = self.parsed.op_chain
        source: dict[str, Any] = {}
        if self.uses_llm and not self.degraded:
            try:
                reply = await ctx.backends.opchain(
                    OpChainRequest(
                        instruction=ctx.info.instruction,
                        landmarks=[lm.name for lm in ctx.priors.landmarks][:5000],
                        backend=self.backend,
                    )
                )
                chain = reply.chain
                ctx.usage.calls += reply.usage.calls
                ctx.usage.prompt_tokens += reply.usage.prompt_tokens
                ctx.usage.completion_tokens += reply.usage.completion_tokens
                source = {"backend": reply.backend, "fallback": reply.fallback}
            except GeoNavError as exc:
                log.warning("%s: op-chain generation failed (%s); using the parse's chain", ctx.episode_id, exc)
                source = {"backend": "orchestrator", "fallback": f"op-chain generation failed: {exc.message[:200]}"}
            if source.get("fallback"):  # recorded like a decision's fallback (EpisodeView.fallbacks)
                ctx.usage.fallbacks += 1
        result = await ctx.backends.query(
            ctx.episode_id, QueryRequest(chain=chain, relax=True, uav_position=(ctx.pose.x, ctx.pose.y)), trace=True
        )
        detail: dict[str, Any] = {
            **source,
            "chain": [op.json_dict() for op in chain],
            "query_trace": result.trace_text,
            "found": result.found,
            "node": result.node_id,
            "relaxed": result.relaxed,
        }
        if result.found and result.position is not None:
            return (result.position.x, result.position.y), detail
        fallback = self._primary()
        if fallback is not None:
            detail["reasoning"] = "query found nothing: fly to the landmark centroid"
            return (fallback.center.x, fallback.center.y), detail
        detail["reasoning"] = "query found nothing and no landmark: stop here"
        return (ctx.pose.x, ctx.pose.y), detail

    async def _best_detection(self) -> tuple[tuple[float, float], dict[str, Any]]:
        """Ablation without HSG: the SCM object layer's best match of class/colour near the landmark."""
        ctx = self.ctx
        assert self.parsed is not None
        layers = await ctx.backends.scm_layers(ctx.episode_id)
        target = self.parsed.target
        wanted = {target.object_class}
        if target.object_class in (ObjectClass.CAR, ObjectClass.VAN_TRUCK):
            wanted = set(resolve_class("vehicle"))
        colors = {c.value for c in target.colors}
        lm = self._primary()
        anchor = (lm.center.x, lm.center.y) if lm else (ctx.pose.x, ctx.pose.y)
        best: tuple[float, float] | None = None
        best_key: tuple[int, float] | None = None
        for obj in layers.objects:
            if obj.object_class not in wanted:
                continue
            colour_miss = 0 if (not colors or (obj.color and obj.color.value in colors)) else 1
            key = (colour_miss, math.hypot(obj.position.x - anchor[0], obj.position.y - anchor[1]))
            if best_key is None or key < best_key:
                best, best_key = (obj.position.x, obj.position.y), key
        if best is None:
            return anchor, {"reasoning": "no matching detection: landmark centroid"}
        return best, {"reasoning": "best detection near the landmark (no HSG)"}

    # --- the reasoner, with the link-loss failsafe ------------------------------------------------

    def _take(self, decision: Decision) -> None:
        self.queue = [a for a in decision.actions if a is not Action.STOP] or list(decision.actions)
        self.since_decision = 0
        if Action.STOP in self.queue and self.current and self.current.strategy is not Strategy.LOCALIZE:
            # Only the Localize controller stops the UAV; a policy's STOP ends its stage instead.
            self.queue = self.queue[: self.queue.index(Action.STOP)]
            if not self.queue:
                self._advance("reasoner asked to stop")

    async def _ask(self, stage: Strategy, goal: SubGoal, rationale: Rationale, *, need_layers: bool) -> Decision:
        ctx = self.ctx
        if self.degraded:
            return Decision(
                reasoning="reasoner unavailable", stage_done=True, backend="orchestrator", fallback="degraded"
            )
        layers: ScmLayers | None = None
        png: str | None = None
        if not ctx.has(Ablation.NO_SCM):
            if need_layers and not self.uses_llm:
                layers = await ctx.backends.scm_layers(ctx.episode_id)
            if self.uses_llm:
                png = base64.b64encode(await ctx.backends.scm_png(ctx.episode_id, 1024)).decode()
        request = DecisionRequest(
            episode_id=ctx.episode_id,
            step=ctx.step,
            stage=stage,
            sub_goal=goal,
            instruction=ctx.info.instruction,
            parsed=self.parsed,
            landmarks=self._mentioned(),
            map_bounds=ctx.priors.bounds,
            pose=ctx.pose,
            ground_level=ctx.ground_level,
            rationale=rationale,
            stage_steps=self.stage_steps,
            stage_trail=self.flown[self.stage_start : ctx.step + 1],
            scm=layers,
            scm_png_b64=png,
            max_actions=min(10, ctx.settings.decision_interval),
            backend=OFFLINE if self.degraded else self.backend,
        )
        decision = await self._call_with_failsafe(request)
        ctx.usage.add(decision)
        ctx.emit(
            "decision",
            {
                "stage": stage.value,
                "step": ctx.step,
                "goal": goal.goal,
                "rationale": rationale.json_dict(),
                "reasoning": decision.reasoning,
                "actions": [a.value for a in decision.actions],
                "stage_done": decision.stage_done,
                "backend": decision.backend,
                "fallback": decision.fallback,
            },
        )
        return decision

    async def _call_with_failsafe(self, request: DecisionRequest) -> Decision:
        """Hold position while the reasoner is silent; after a bounded time fall back to offline."""
        ctx = self.ctx
        settings = ctx.settings
        started = time.monotonic()
        delay = 0.2
        while True:
            try:
                return await ctx.backends.decide(request, timeout=settings.reasoner_deadline_s)
            except GeoNavError as exc:
                waited = time.monotonic() - started
                ctx.emit("hold", {"step": ctx.step, "reason": exc.message[:300], "waited_s": round(waited, 2)})
                if waited >= settings.reasoner_give_up_s:
                    return await self._give_up(request, exc)
            await asyncio.sleep(delay)
            delay = min(delay * 2, 2.0)

    async def _give_up(self, request: DecisionRequest, exc: GeoNavError) -> Decision:
        ctx = self.ctx
        if request.backend != OFFLINE:
            try:
                offline = request.model_copy(update={"backend": OFFLINE})
                decision = await ctx.backends.decide(offline, timeout=ctx.settings.reasoner_deadline_s)
                return decision.model_copy(update={"fallback": f"reasoner did not answer: {exc.message[:200]}"})
            except GeoNavError:
                pass
        # The reasoner service itself is gone: like an autopilot's link-loss action, go straight
        # for the landmark and localize with the scene graph.
        self.degraded = True
        ctx.emit("fallback", {"step": ctx.step, "reason": f"reasoner unavailable: {exc.message[:200]}"})
        return Decision(
            reasoning="reasoner unavailable: deterministic fallback to Localize",
            actions=[],
            stage_done=True,
            backend="orchestrator",
            fallback=f"reasoner unavailable: {exc.message[:200]}",
        )
