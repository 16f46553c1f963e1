"""The deterministic controller of the Localize stage: fly to a point with planar moves, then stop."""

from __future__ import annotations

import math

from shared.geometry import Bounds
from shared.schemas import MOVE_STEP_M, PLANAR_MOVES, Action

#: Stop once the remaining distance is within half a move (the best the 5 m grid can do).
ARRIVAL_M = MOVE_STEP_M / 2


def best_move(x: float, y: float, tx: float, ty: float) -> Action | None:
    """The planar move that brings (x, y) closest to (tx, ty); None if none gets closer."""
    here = math.hypot(tx - x, ty - y)
    best, best_d = None, here
    for action, (dx, dy) in PLANAR_MOVES.items():
        d = math.hypot(tx - x - dx, ty - y - dy)
        if d < best_d - 1e-9:
            best, best_d = action, d
    return best


def path_to(
    x: float, y: float, tx: float, ty: float, *, limit: int, bounds: Bounds | None = None, stop: bool = True
) -> list[Action]:
    """Moves from (x, y) to within ARRIVAL_M of the target (clamped into bounds), then STOP."""
    if bounds is not None:
        tx, ty = bounds.clamp(tx, ty)
    out: list[Action] = []
    while len(out) < limit and math.hypot(tx - x, ty - y) > ARRIVAL_M:
        move = best_move(x, y, tx, ty)
        if move is None:
            break
        dx, dy = PLANAR_MOVES[move]
        x, y = x + dx, y + dy
        out.append(move)
    if stop and len(out) < limit:
        out.append(Action.STOP)
    return out


def steps_needed(x: float, y: float, tx: float, ty: float) -> int:
    """Moves the controller needs to reach (tx, ty) (octile distance on the 5 m move grid)."""
    dx, dy = abs(tx - x), abs(ty - y)
    diag = min(dx, dy) / (MOVE_STEP_M / math.sqrt(2))
    straight = (max(dx, dy) - min(dx, dy)) / MOVE_STEP_M
    return math.ceil(diag + straight)
