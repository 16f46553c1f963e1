"""The stage scheduler: plan shapes and the checks every plan passes."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from services.reasoner.parsing import InstructionParser
from services.reasoner.planner import check_plan, describe_target, offline_plan
from shared.errors import InvalidInput
from shared.schemas import Plan, Strategy, SubGoal

PARSER = InstructionParser()
NAMES = ["One Stop", "Walsall Road"]


def test_usual_plan_is_navigate_search_localize_about_the_primary_landmark():
    plan = offline_plan(PARSER.parse("The white car parked north of the One Stop building", NAMES))
    assert [g.strategy for g in plan.sub_goals] == [Strategy.NAVIGATE, Strategy.SEARCH, Strategy.LOCALIZE]
    assert {g.landmark for g in plan.sub_goals} == {"One Stop"}
    assert "north side of One Stop" in plan.sub_goals[0].goal
    assert "the white car" in plan.sub_goals[1].goal
    check_plan(plan, NAMES)


def test_without_a_landmark_search_around_the_start():
    plan = offline_plan(PARSER.parse("the gray van", NAMES))
    assert [g.strategy for g in plan.sub_goals] == [Strategy.SEARCH, Strategy.LOCALIZE]
    assert all(g.landmark is None for g in plan.sub_goals)


def test_describe_target_mentions_roof():
    parsed = PARSER.parse("A white house with a red roof", []).parsed
    assert describe_target(parsed) == "the white house (red roof)"


def test_unknown_strategy_is_rejected_not_treated_as_localize():
    with pytest.raises(ValidationError):
        SubGoal(goal="fly", strategy="Teleport")
    assert SubGoal(goal="x", strategy="Locate").strategy is Strategy.LOCALIZE


def _plan(*strategies: str, landmark: str | None = "One Stop") -> Plan:
    return Plan(sub_goals=[SubGoal(goal=f"g{i}", strategy=s, landmark=landmark) for i, s in enumerate(strategies)])


@pytest.mark.parametrize(
    "strategies",
    [("Search", "Navigate", "Localize"), ("Navigate", "Search"), ("Localize", "Search"), ("Navigate",)],
)
def test_out_of_order_or_unfinished_plans_are_rejected(strategies):
    with pytest.raises(InvalidInput):
        check_plan(_plan(*strategies), NAMES)


def test_navigate_needs_a_known_landmark():
    with pytest.raises(InvalidInput):
        check_plan(_plan("Navigate", "Localize", landmark="Atlantis"), NAMES)


def test_landmark_names_are_grounded():
    plan = check_plan(_plan("Navigate", "Search", "Localize", landmark="one-stop"), NAMES)
    assert {g.landmark for g in plan.sub_goals} == {"One Stop"}
