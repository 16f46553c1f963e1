"""Primitive-move sequences on the 5 m planar grid of the action space."""

from __future__ import annotations

import math
from collections.abc import Callable

from shared.geometry import Bounds
from shared.schemas.actions import MOVE_STEP_M, PLANAR_MOVES, Action

ARRIVAL_M = MOVE_STEP_M / 2


def best_move(x: float, y: float, tx: float, ty: float, bounds: Bounds | None = None) -> Action | None:
    """The planar move that brings (x, y) closest to (tx, ty) and stays inside ``bounds``."""
    here = math.hypot(tx - x, ty - y)
    best, best_d = None, here
    for action, (dx, dy) in PLANAR_MOVES.items():
        nx, ny = x + dx, y + dy
        if bounds is not None and not bounds.contains(nx, ny):
            continue
        d = math.hypot(tx - nx, ty - ny)
        if d < best_d - 1e-9:
            best, best_d = action, d
    return best


def moves_toward(
    x: float,
    y: float,
    tx: float,
    ty: float,
    *,
    limit: int,
    bounds: Bounds | None = None,
    until: Callable[[float, float], bool] | None = None,
) -> list[Action]:
    """Up to ``limit`` moves toward (tx, ty); stops on arrival or when ``until(x, y)`` holds."""
    out: list[Action] = []
    while len(out) < limit and math.hypot(tx - x, ty - y) > ARRIVAL_M:
        if until is not None and until(x, y):
            break
        move = best_move(x, y, tx, ty, bounds)
        if move is None:
            break
        dx, dy = PLANAR_MOVES[move]
        x, y = x + dx, y + dy
        out.append(move)
    return out


def replay(x: float, y: float, actions: list[Action]) -> list[tuple[float, float]]:
    """Positions after each planar move (other actions leave the position unchanged)."""
    out = []
    for a in actions:
        dx, dy = PLANAR_MOVES.get(a, (0.0, 0.0))
        x, y = x + dx, y + dy
        out.append((x, y))
    return out


def octile_steps(dx: float, dy: float) -> float:
    """Moves needed to cover (dx, dy) with 8-way 5 m moves."""
    ax, ay = abs(dx), abs(dy)
    return (min(ax, ay) * math.sqrt(2) + (max(ax, ay) - min(ax, ay))) / MOVE_STEP_M


def hold_course(x: float, y: float, actions: list[Action], *, limit: int, bounds: Bounds | None = None) -> list[Action]:
    """A plan shorter than the decision interval, continued on its last planar heading (inside ``bounds``).

    The orchestrator asks for a decision when the queue runs out, so a model that answers two moves
    at a time would be asked five times as often as the paper's one call per interval; a plan that
    stops, or has no planar move to continue, is left as it is.
    """
    heading = next((a for a in reversed(actions) if a in PLANAR_MOVES), None)
    if heading is None or Action.STOP in actions:
        return actions
    out = list(actions)
    (px, py), (dx, dy) = (replay(x, y, out)[-1] if out else (x, y)), PLANAR_MOVES[heading]
    while len(out) < limit and (bounds is None or bounds.contains(px + dx, py + dy)):
        px, py = px + dx, py + dy
        out.append(heading)
    return out
