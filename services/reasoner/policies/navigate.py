"""Offline Navigate: the straightest 8-way path toward the part of the landmark the relation names.

Heads for the nearest point of the landmark's *focus* (the side the relation points to, or the
stretch of a road nearest another landmark) and stops planning once the UAV will be within
``nav_done_distance_m`` (50 m, the paper's switch) of that focus, so no step is spent past the
switch; ``stage_done`` is set when it already is.
"""

from __future__ import annotations

from collections import Counter

from services.reasoner.policies.base import POLICIES, PolicyContext, StagePolicy, focus_for, sub_goal_landmark, where
from services.reasoner.policies.moves import moves_toward, replay
from services.reasoner.policies.regions import distance_to, nearest_point
from shared.schemas.actions import Action
from shared.schemas.decision import Decision, DecisionRequest
from shared.schemas.vocab import Strategy


def summarize(actions: list[Action]) -> str:
    if not actions:
        return "no moves"
    counts = Counter(a.value for a in actions)
    return ", ".join(f"{name}×{n}" for name, n in counts.items())


@POLICIES.register(Strategy.NAVIGATE.value)
class NavigatePolicy(StagePolicy):
    stage = Strategy.NAVIGATE.value

    def decide(self, req: DecisionRequest, ctx: PolicyContext) -> Decision:
        done_m = ctx.settings.nav_done_distance_m
        lm = sub_goal_landmark(req, ctx)
        x, y = req.pose.x, req.pose.y
        if lm is None:
            return Decision(
                reasoning="Navigate: the sub-goal names no known landmark; nothing to fly to.", stage_done=True
            )
        f = focus_for(req, ctx, lm)
        # The switch is judged on the focus: for "near the corner with X" on a 400 m road, being
        # 50 m from some other stretch of the road is not being at the landmark the text is about.
        d = distance_to(f.focus, x, y)
        c = lm.center
        if d <= done_m:
            text = f"Navigate: within {d:.0f} m of {lm.name} (≤ {done_m:.0f} m); the landmark region is reached."
            return Decision(reasoning=text, stage_done=True)
        gx, gy = nearest_point(f.focus, x, y)
        bounds = req.map_bounds.to_bounds()
        gx, gy = bounds.clamp(gx, gy)
        actions = moves_toward(
            x,
            y,
            gx,
            gy,
            limit=req.max_actions,
            bounds=bounds,
            until=lambda px, py: distance_to(f.focus, px, py) <= done_m,
        )
        if not actions:  # the map edge is in the way: nothing gets closer, so hand over to Search
            text = f"Navigate: {lm.name} is {d:.0f} m away but no move inside the map gets closer; stopping here."
            return Decision(reasoning=text, waypoint=(gx, gy), stage_done=True)
        end = replay(x, y, actions)[-1]
        left = distance_to(f.focus, *end)
        text = (
            f"Navigate: {lm.name} is {where(x, y, c.x, c.y)} (centroid), its region {d:.0f} m away. "
            f"Heading for {f.note} at ({gx:.0f}, {gy:.0f}), {where(x, y, gx, gy)}. "
            f"Moves: {summarize(actions)}; {left:.0f} m from the region after them."
        )
        return Decision(reasoning=text[:4000], actions=actions, waypoint=(gx, gy), stage_done=False)
