"""Offline Localize: the operation chain for the memory service, plus the best candidate in view.

The orchestrator runs the chain on the HSG and flies there with its deterministic controller
(paper Algorithm 1); the waypoint here is the SCM's best matching object, a fallback it may use
when the query finds nothing.
"""

from __future__ import annotations

from shapely.geometry import box

from services.reasoner.policies.base import POLICIES, PolicyContext, StagePolicy, focus_for, sub_goal_landmark, where
from services.reasoner.policies.moves import moves_toward
from services.reasoner.policies.regions import search_area
from services.reasoner.policies.search import best_candidate
from shared.schemas.decision import Decision, DecisionRequest
from shared.schemas.query import Operation
from shared.schemas.vocab import Strategy


def chain_text(chain: list[Operation]) -> str:
    parts = []
    for op in chain:
        args = [repr(a) for a in op.args] + [f"{k}={v!r}" for k, v in op.kwargs.items()]
        parts.append(f"{op.method.value}({', '.join(args)})")
    return " → ".join(parts)


@POLICIES.register(Strategy.LOCALIZE.value)
class LocalizePolicy(StagePolicy):
    stage = Strategy.LOCALIZE.value

    def decide(self, req: DecisionRequest, ctx: PolicyContext) -> Decision:
        chain = list(req.parsed.op_chain) if req.parsed is not None else ctx.detail.op_chain
        text = f"Localize: query the scene graph with {chain_text(chain)}."
        waypoint = None
        actions = []
        if req.scm is not None and req.scm.objects:
            lm = sub_goal_landmark(req, ctx)
            bounds = req.map_bounds.to_bounds()
            geom = (
                search_area(focus_for(req, ctx, lm), bounds, ctx.settings.search_radius_m)
                if lm is not None
                else box(bounds.x_min, bounds.y_min, bounds.x_max, bounds.y_max)
            )
            cand = best_candidate(req.scm.objects, ctx.detail, geom, 0.0)
            if cand is not None:
                o = cand.obj
                waypoint = (o.position.x, o.position.y)
                actions = moves_toward(req.pose.x, req.pose.y, *waypoint, limit=req.max_actions, bounds=bounds)
                text += f" Best matching object in the SCM: {o.id} {where(req.pose.x, req.pose.y, *waypoint)}."
        return Decision(reasoning=text[:4000], actions=actions, waypoint=waypoint, stage_done=True, op_chain=chain)
