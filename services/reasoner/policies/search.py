"""Offline Search: cover the landmark's surroundings by coverage planning on the explored grid.

The search area is the landmark's focus grown by ``search_radius_m`` (biased to the relation's
side, clipped to the map); with no landmark, a disc around where Search began. A cell counts as
*covered* when the SCM's explored layer has it (ground already seen during Navigate counts: no step
is spent seeing it again). For a scene graph that only ingests detections during Search
(ARCHITECTURE §4 allows it), ``search_counts_earlier_views=false`` counts only the camera footprints
taken during this Search stage, which the reasoner remembers per episode; a request without SCM
layers is planned on that memory alone.

Planning is greedy receding-horizon coverage: pick the viewpoint (a lattice point) with the most
uncovered area per step of travel, move toward it, mark what the footprint will see, repeat until
``max_actions`` moves are planned. Nothing is ever planned twice over, so the path does not wander.

Done when coverage ≥ ``search_coverage_done``, or a confident candidate (class and colour match,
the named neighbours nearby) is in the SCM's object layer inside the area once a little of it was
covered, or the Search step budget is spent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Point as ShPoint
from shapely.geometry import box
from shapely.geometry.base import BaseGeometry

from services.reasoner.parsing import ParseDetail
from services.reasoner.policies.base import POLICIES, PolicyContext, StagePolicy, focus_for, sub_goal_landmark, where
from services.reasoner.policies.grid import BoolGrid, Grid, box_sums, footprint_half_side, integral
from services.reasoner.policies.moves import ARRIVAL_M, best_move
from services.reasoner.policies.navigate import summarize
from services.reasoner.policies.regions import search_area
from shared.geometry import Bounds
from shared.schemas.actions import MOVE_STEP_M, PLANAR_MOVES, Action
from shared.schemas.decision import Decision, DecisionRequest, ObjectSummary
from shared.schemas.vocab import VEHICLE_CLASSES, Color, ObjectClass, Relation, Strategy

#: Colours a detector may report for a described colour.
COLOR_MATCHES: dict[Color, frozenset[Color]] = {
    Color.GRAY: frozenset({Color.GRAY, Color.SILVER}),
    Color.SILVER: frozenset({Color.SILVER, Color.GRAY, Color.WHITE}),
    Color.RED: frozenset({Color.RED, Color.DARK_RED}),
    Color.DARK_RED: frozenset({Color.DARK_RED, Color.RED, Color.BROWN}),
    Color.BLUE: frozenset({Color.BLUE, Color.LIGHT_BLUE, Color.DARK_BLUE}),
    Color.LIGHT_BLUE: frozenset({Color.LIGHT_BLUE, Color.BLUE}),
    Color.DARK_BLUE: frozenset({Color.DARK_BLUE, Color.BLUE, Color.BLACK}),
    Color.BROWN: frozenset({Color.BROWN, Color.DARK_RED, Color.BEIGE}),
    Color.BEIGE: frozenset({Color.BEIGE, Color.BROWN, Color.WHITE}),
}
NEIGHBOUR_RADIUS_M = 12.0
#: Relations the class-and-colour candidate test cannot check.
UNCHECKABLE = frozenset({Relation.ORDINAL, Relation.ROW, Relation.CORNER})
CROWD_K0 = 3.0  # steps added to every viewpoint's travel cost (favours big gains over crumbs)


def wanted_colors(detail: ParseDetail) -> frozenset[Color]:
    t = detail.parsed.target
    base = detail.roof_colors if t.object_class is ObjectClass.BUILDING and detail.roof_colors else tuple(t.colors)
    out: set[Color] = set()
    for c in base:
        out |= COLOR_MATCHES.get(c, frozenset({c}))
    return frozenset(out)


def class_matches(target: ObjectClass, seen: ObjectClass) -> bool:
    return seen is target or (target in VEHICLE_CLASSES and seen in VEHICLE_CLASSES)


@dataclass(frozen=True)
class Candidate:
    obj: ObjectSummary
    neighbours: int


def best_candidate(
    objects: list[ObjectSummary], detail: ParseDetail, area: BaseGeometry, min_conf: float
) -> Candidate | None:
    """The most confident object matching the target inside the area, with its named neighbours."""
    target = detail.parsed.target.object_class
    if target is ObjectClass.OTHER:
        return None
    if UNCHECKABLE & set(detail.parsed.relations):
        # "the 4th house from X", "the middle row", "at the corner": class and colour say nothing
        # about those; the orchestrator's full-chain match decides instead.
        return None
    colours = wanted_colors(detail)
    need = [s for s in detail.parsed.surroundings if s.relation in (Relation.BETWEEN, Relation.NEXT_TO)]
    need_n = 2 if any(s.relation is Relation.BETWEEN for s in need) else (1 if need else 0)
    need_classes = {s.object_class for s in need}
    best: Candidate | None = None
    for o in objects:
        if o.confidence < min_conf or not class_matches(target, o.object_class):
            continue
        if colours and (o.color is None or o.color not in colours):
            continue
        if not area.buffer(5.0).contains(ShPoint(o.position.x, o.position.y)):
            continue
        near = sum(
            1
            for other in objects
            if other.id != o.id
            and any(class_matches(c, other.object_class) for c in need_classes)
            and math.hypot(other.position.x - o.position.x, other.position.y - o.position.y) <= NEIGHBOUR_RADIUS_M
        )
        if near < need_n:
            continue
        if best is None or (o.confidence, o.sightings) > (best.obj.confidence, best.obj.sightings):
            best = Candidate(o, near)
    return best


def octile_steps_array(dx: NDArray[np.float64], dy: NDArray[np.float64]) -> NDArray[np.float64]:
    ax, ay = np.abs(dx), np.abs(dy)
    lo, hi = np.minimum(ax, ay), np.maximum(ax, ay)
    out: NDArray[np.float64] = (lo * math.sqrt(2.0) + (hi - lo)) / MOVE_STEP_M
    return out


@dataclass
class CoveragePlan:
    actions: list[Action]
    waypoints: list[tuple[float, float]]


def plan_coverage(
    grid: Grid,
    todo: BoolGrid,
    x: float,
    y: float,
    *,
    half: float,
    limit: int,
    bounds: Bounds,
    spacing: float,
    min_gain: int,
) -> CoveragePlan:
    """Greedy receding-horizon coverage of ``todo`` (marked off in place as it is planned)."""
    rows, cols = np.nonzero(todo)
    if rows.size == 0:
        return CoveragePlan([], [])
    b = grid.bounds
    xs = b.x_min + (cols + 0.5) * grid.cell
    ys = b.y_max - (rows + 0.5) * grid.cell
    lx = np.arange(max(bounds.x_min, xs.min() - half), min(bounds.x_max, xs.max() + half) + 1e-9, spacing)
    ly = np.arange(max(bounds.y_min, ys.min() - half), min(bounds.y_max, ys.max() + half) + 1e-9, spacing)
    if lx.size == 0 or ly.size == 0:
        return CoveragePlan([], [])
    px, py = (a.ravel() for a in np.meshgrid(lx, ly))
    h, w = grid.shape
    c0 = np.clip(np.ceil((px - half - b.x_min) / grid.cell - 0.5), 0, w).astype(np.int64)
    c1 = np.clip(np.floor((px + half - b.x_min) / grid.cell - 0.5) + 1, 0, w).astype(np.int64)
    r0 = np.clip(np.ceil((b.y_max - (py + half)) / grid.cell - 0.5), 0, h).astype(np.int64)
    r1 = np.clip(np.floor((b.y_max - (py - half)) / grid.cell - 0.5) + 1, 0, h).astype(np.int64)
    actions: list[Action] = []
    waypoints: list[tuple[float, float]] = []
    target: tuple[float, float] | None = None
    stalls = 0
    while len(actions) < limit:
        if target is None:
            gains = box_sums(integral(todo), r0, r1, c0, c1)
            if gains.max(initial=0) < min_gain:
                break
            cost = octile_steps_array(px - x, py - y)
            score = np.where(gains >= min_gain, gains / (cost + CROWD_K0), -1.0)
            i = int(np.argmax(score))
            target = (float(px[i]), float(py[i]))
            waypoints.append(target)
        move = best_move(x, y, target[0], target[1], bounds)
        if move is None:  # there already (or walled in by the map edge): take the next viewpoint
            grid.mark(todo, x, y, half, False)
            stalls += 1
            target = None
            if stalls > 2:
                break
            continue
        stalls = 0
        dx, dy = PLANAR_MOVES[move]
        x, y = x + dx, y + dy
        actions.append(move)
        grid.mark(todo, x, y, half, False)
        rs, cs = grid.square(target[0], target[1], half)
        if math.hypot(target[0] - x, target[1] - y) <= ARRIVAL_M or not todo[rs, cs].any():
            target = None
    return CoveragePlan(actions, waypoints)


@POLICIES.register(Strategy.SEARCH.value)
class SearchPolicy(StagePolicy):
    stage = Strategy.SEARCH.value

    def decide(self, req: DecisionRequest, ctx: PolicyContext) -> Decision:
        s = ctx.settings
        bounds = req.map_bounds.to_bounds()
        x, y = req.pose.x, req.pose.y
        half = footprint_half_side(req.pose.z - req.ground_level, req.pose.yaw)
        lm = sub_goal_landmark(req, ctx)
        if lm is not None:
            area = search_area(focus_for(req, ctx, lm), bounds, s.search_radius_m)
            label = f"around {focus_for(req, ctx, lm).note}"
        else:
            began = req.stage_trail[0] if req.stage_trail else req.pose
            ax, ay = began.x, began.y
            area = (
                ShPoint(ax, ay)
                .buffer(s.search_no_landmark_radius_m)
                .intersection(box(bounds.x_min, bounds.y_min, bounds.x_max, bounds.y_max))
            )
            label = f"within {s.search_no_landmark_radius_m:.0f} m of where Search began"
        grid, covered = self._covered(req, ctx, bounds, half)
        region = grid.mask(area)
        if not region.any():
            region = grid.mask(area.buffer(grid.cell))
        n = int(region.sum())
        coverage = float((region & covered).sum()) / n if n else 1.0
        cand = None
        if req.scm is not None:
            cand = best_candidate(req.scm.objects, ctx.detail, area, s.search_candidate_confidence)
        head = f"Search {label}: {coverage:.0%} of {area.area / 1e4:.2f} ha covered in {req.stage_steps} steps."
        if cand is not None and coverage >= s.search_candidate_min_coverage:
            o = cand.obj
            colour = f"{o.color.value} " if o.color else ""
            text = (
                f"{head} A confident candidate is in view: {colour}{o.object_class.value} {o.id} "
                f"(confidence {o.confidence:.2f}, {o.sightings} sightings, {cand.neighbours} named neighbours) "
                f"{where(x, y, o.position.x, o.position.y)}."
            )
            return Decision(reasoning=text, waypoint=(o.position.x, o.position.y), stage_done=True, coverage=coverage)
        if coverage >= s.search_coverage_done:
            return Decision(
                reasoning=f"{head} Coverage reached {s.search_coverage_done:.0%}; search done.",
                stage_done=True,
                coverage=coverage,
            )
        if req.stage_steps >= s.search_step_budget:
            return Decision(
                reasoning=f"{head} The Search step budget ({s.search_step_budget}) is spent.",
                stage_done=True,
                coverage=coverage,
            )
        todo = region & ~covered
        footprint_cells = max(1, int((2 * half / grid.cell) ** 2))
        plan = plan_coverage(
            grid,
            todo,
            x,
            y,
            half=half,
            limit=req.max_actions,
            bounds=bounds,
            spacing=s.search_viewpoint_spacing_m,
            min_gain=max(1, footprint_cells // 200),
        )
        if not plan.actions:
            return Decision(
                reasoning=f"{head} No reachable uncovered ground is left; search done.",
                stage_done=True,
                coverage=coverage,
            )
        wx, wy = plan.waypoints[0]
        text = (
            f"{head} Next viewpoint ({wx:.0f}, {wy:.0f}), {where(x, y, wx, wy)}, over the largest uncovered part; "
            f"moves: {summarize(plan.actions)}."
        )
        return Decision(
            reasoning=text[:4000], actions=plan.actions, waypoint=(wx, wy), stage_done=False, coverage=coverage
        )

    def _covered(self, req: DecisionRequest, ctx: PolicyContext, bounds: Bounds, half: float) -> tuple[Grid, BoolGrid]:
        """The grid to plan on and its covered cells: the footprints flown in this Search, and when
        the request carries the SCM, only what the map confirms was seen there (or all it has seen,
        where ``search_counts_earlier_views`` says so)."""
        grid = Grid.of(req.scm) if req.scm is not None else Grid.blank(bounds, ctx.settings.virtual_cell_m)
        flown = np.zeros(grid.shape, dtype=bool)
        for p in req.stage_trail:
            grid.mark(flown, p.x, p.y, footprint_half_side(p.z - req.ground_level, p.yaw))
        here = np.zeros(grid.shape, dtype=bool)
        grid.mark(here, req.pose.x, req.pose.y, half)
        if req.scm is None:
            return grid, flown | here
        if ctx.settings.search_counts_earlier_views:
            return grid, grid.explored | here
        return grid, (flown | here) & (grid.explored | here)
