"""Stage policies: one per strategy, registered by stage name, chosen by the request's stage."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

from services.reasoner.parsing import ParseDetail
from services.reasoner.policies.regions import Focus, find_landmark, focus_of
from shared.geometry import compass8, compass_bearing_deg
from shared.registry import Registry
from shared.schemas.decision import Decision, DecisionRequest
from shared.schemas.priors import Landmark
from shared.settings import ReasonerSettings


@dataclass(frozen=True)
class PolicyContext:
    """What a policy may use besides the request: no per-episode state, so a decision is a function
    of its request."""

    settings: ReasonerSettings
    detail: ParseDetail  # the offline parse of the request's instruction


class StagePolicy(ABC):
    """Decides the next primitive actions for one stage (offline, deterministic)."""

    stage: str = ""

    @abstractmethod
    def decide(self, req: DecisionRequest, ctx: PolicyContext) -> Decision: ...


POLICIES: Registry[StagePolicy] = Registry("stage policy", StagePolicy)


def sub_goal_landmark(req: DecisionRequest, ctx: PolicyContext) -> Landmark | None:
    """The landmark of the sub-goal, else the parse's primary landmark (among the request's)."""
    for name in (req.sub_goal.landmark, req.parsed.primary_landmark if req.parsed else None):
        lm = find_landmark(name, req.landmarks)
        if lm is not None:
            return lm
    return find_landmark(ctx.detail.parsed.primary_landmark, req.landmarks)


def focus_for(req: DecisionRequest, ctx: PolicyContext, lm: Landmark) -> Focus:
    s = ctx.settings
    return focus_of(
        lm, ctx.detail, req.landmarks, stretch_radius_m=s.road_stretch_radius_m, side_margin_m=s.side_margin_m
    )


def where(x: float, y: float, tx: float, ty: float) -> str:
    """ "183 m at 047° (northeast)": how people read distance and bearing."""
    d = math.hypot(tx - x, ty - y)
    if d < 0.5:
        return "here"
    return f"{d:.0f} m at {compass_bearing_deg((x, y), (tx, ty)):03.0f}° ({compass8(tx - x, ty - y)})"
