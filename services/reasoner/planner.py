"""The stage scheduler (paper §4.1, appendix A): instruction + priors → ordered sub-goals.

Offline, the plan follows from the parse: Navigate to the anchoring landmark (the side the
relation points to), Search around it, Localize the target; with no landmark, Search around the
start, then Localize. Every plan — offline or from an LLM — goes through :func:`check_plan`: known
strategies only (the schema rejects others), Navigate → Search → Localize order, ending with
Localize, landmarks grounded to the priors. The reference code instead treated an unknown strategy
as Locate and never finished it.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

from services.reasoner.parsing import ParseDetail
from services.reasoner.parsing.landmarks import LandmarkGrounder
from shared.errors import InvalidInput
from shared.schemas.instruction import ParsedInstruction
from shared.schemas.plan import Plan, SubGoal
from shared.schemas.vocab import ObjectClass, Strategy

_ORDER = {Strategy.NAVIGATE: 0, Strategy.SEARCH: 1, Strategy.LOCALIZE: 2}
_NOUN = {
    ObjectClass.VAN_TRUCK: "van or truck",
    ObjectClass.PARKING_LOT: "parking lot",
    ObjectClass.TREE_VEGETATION: "tree",
    ObjectClass.OTHER: "target",
}


def describe_target(parsed: ParsedInstruction) -> str:
    """ "the dark red car", "the white and blue building (gray roof)"."""
    t = parsed.target
    colours = " and ".join(c.value.replace("_", " ") for c in t.colors)
    noun = t.attributes.get("kind") or _NOUN.get(t.object_class, t.object_class.value)
    text = " ".join(p for p in ("the", colours, noun) if p)
    roof = t.attributes.get("roof")
    if roof:
        text += f" ({roof.replace(',', ' and ').replace('_', ' ')} roof)"
    return text


def offline_plan(detail: ParseDetail) -> Plan:
    parsed = detail.parsed
    target = describe_target(parsed)
    primary = parsed.primary_landmark
    if primary is None:
        goals = [
            SubGoal(
                goal=f"Search the surroundings of the start for {target}",
                desired_state="The area around the start is covered or a matching object is in view",
                strategy=Strategy.SEARCH,
            ),
            SubGoal(
                goal=f"Localize {target}",
                desired_state="Target identified and the UAV stopped within 20 m of it",
                strategy=Strategy.LOCALIZE,
            ),
        ]
        summary = f"No landmark is named: search around the start for {target}, then localize it."
        return Plan(summary=summary, sub_goals=goals, backend="offline")
    side = f"the {detail.primary_side} side of " if detail.primary_side else ""
    around = f"{side}{primary}" if side else f"around {primary}"
    goals = [
        SubGoal(
            goal=f"Navigate to {side}{primary}",
            desired_state=f"UAV within 50 m of {primary}" + (f", on its {detail.primary_side} side" if side else ""),
            strategy=Strategy.NAVIGATE,
            landmark=primary,
        ),
        SubGoal(
            goal=f"Search {around} for {target}",
            desired_state=f"The surroundings of {primary} are covered or {target} is in view",
            strategy=Strategy.SEARCH,
            landmark=primary,
        ),
        SubGoal(
            goal=f"Localize {target}",
            desired_state="Target identified and the UAV stopped within 20 m of it",
            strategy=Strategy.LOCALIZE,
            landmark=primary,
        ),
    ]
    summary = f"Fly to {side}{primary}, search {around} for {target}, then localize it with the scene graph."
    return Plan(summary=summary[:1000], sub_goals=goals, backend="offline")


def check_plan(plan: Plan, landmark_names: Sequence[str]) -> Plan:
    """Reject plans out of order or not ending in Localize; ground sub-goal landmarks (or drop them)."""
    ranks = [_ORDER[g.strategy] for g in plan.sub_goals]
    if any(b < a for a, b in pairwise(ranks)):
        raise InvalidInput("plan strategies must run Navigate → Search → Localize")
    if plan.sub_goals[-1].strategy is not Strategy.LOCALIZE:
        raise InvalidInput("a plan must end with a Localize sub-goal")
    grounder = LandmarkGrounder(landmark_names)
    goals = []
    for g in plan.sub_goals:
        name = grounder.resolve(g.landmark) if g.landmark else None
        if g.strategy is Strategy.NAVIGATE and name is None:
            raise InvalidInput(f"Navigate sub-goal names no known landmark ({(g.landmark or '')[:60]!r})")
        goals.append(g.model_copy(update={"landmark": name}))
    return plan.model_copy(update={"sub_goals": goals})
