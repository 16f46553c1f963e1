"""Small builders for reasoner tests: landmarks, SCM layers, decision requests, a flight loop."""

from __future__ import annotations

import math
from typing import Any

from services.reasoner.parsing import InstructionParser
from services.reasoner.policies import POLICIES, PolicyContext
from services.reasoner.policies.grid import Grid, encode_explored, footprint_half_side
from shared.schemas import (
    PLANAR_MOVES,
    BoundsModel,
    Decision,
    DecisionRequest,
    Landmark,
    ObjectSummary,
    Rationale,
    ScmLayers,
    Strategy,
    SubGoal,
)
from shared.settings import ReasonerSettings

BOUNDS = BoundsModel(x_min=0, y_min=0, x_max=400, y_max=400)
GROUND = 5.0
ONE_STOP = Landmark(name="One Stop", category="building", polygon=[(200, 200), (260, 200), (260, 240), (200, 240)])
WALSALL = Landmark(name="Walsall Road", category="road", polygon=[(0, 150), (400, 150), (400, 160), (0, 160)])
MCD = Landmark(name="McDonald's", category="building", polygon=[(330, 170), (360, 170), (360, 190), (330, 190)])
LANDMARKS = [ONE_STOP, WALSALL, MCD]
PARSER = InstructionParser()


def settings(**kw: Any) -> ReasonerSettings:
    return ReasonerSettings(semantic_classes=False, **kw)


def layers(grid: Grid, objects: list[ObjectSummary] | None = None) -> ScmLayers:
    h, w = grid.shape
    return ScmLayers(
        bounds=BOUNDS,
        cell_m=grid.cell,
        width=w,
        height=h,
        explored_b64=encode_explored(grid.explored),
        objects=objects or [],
    )


def request(
    instruction: str,
    stage: Strategy,
    pose: tuple[float, float, float, float],
    *,
    landmark: str | None = "One Stop",
    scm: ScmLayers | None = None,
    stage_steps: int = 0,
    episode: str = "ep1",
    landmarks: list[Landmark] | None = None,
    **kw: Any,
) -> DecisionRequest:
    return DecisionRequest(
        episode_id=episode,
        step=0,
        stage=stage,
        sub_goal=SubGoal(goal="test", strategy=stage, landmark=landmark),
        instruction=instruction,
        landmarks=LANDMARKS if landmarks is None else landmarks,
        map_bounds=BOUNDS,
        pose=pose,
        ground_level=GROUND,
        rationale=Rationale(),
        stage_steps=stage_steps,
        scm=scm,
        **kw,
    )


def decide(req: DecisionRequest, **kw: Any) -> Decision:
    detail = PARSER.parse(req.instruction, [lm.name for lm in req.landmarks])
    ctx = PolicyContext(settings(**kw), detail)
    return POLICIES.get(req.stage.value)().decide(req, ctx)


def fly(
    instruction: str,
    start: tuple[float, float],
    *,
    stage: Strategy = Strategy.SEARCH,
    with_scm: bool = True,
    max_steps: int = 200,
    landmark: str | None = "One Stop",
    objects: list[ObjectSummary] | None = None,
    **kw: Any,
) -> dict[str, Any]:
    """Run one stage's policy in a loop, executing its actions, as the orchestrator would."""
    grid = Grid.blank(BOUNDS.to_bounds(), 2.0)
    x, y = start
    pose_z, yaw = GROUND + 50.0, math.pi / 2
    half = footprint_half_side(50.0, yaw)
    steps = 0
    positions = [(x, y)]
    decisions: list[Decision] = []
    while steps < max_steps:
        grid.mark(grid.explored, x, y, half)
        scm = layers(grid, objects) if with_scm else None
        trail = [(px, py, pose_z, yaw) for px, py in positions]
        req = request(
            instruction, stage, (x, y, pose_z, yaw), scm=scm, stage_steps=steps, landmark=landmark, stage_trail=trail
        )
        d = decide(req, **kw)
        decisions.append(d)
        if d.stage_done:
            break
        assert d.actions, d.reasoning
        for a in d.actions:
            dx, dy = PLANAR_MOVES[a]
            x, y = x + dx, y + dy
            assert BOUNDS.to_bounds().contains(x, y)
            steps += 1
            positions.append((x, y))
            grid.mark(grid.explored, x, y, half)
    return {"steps": steps, "positions": positions, "decisions": decisions, "grid": grid}


def unique_fraction(positions: list[tuple[float, float]]) -> float:
    keys = {(round(px, 1), round(py, 1)) for px, py in positions}
    return len(keys) / len(positions)


def explored_grid(rows_north: int = 0) -> Grid:
    g = Grid.blank(BOUNDS.to_bounds(), 10.0)
    g.explored[:rows_north, :] = True
    return g
