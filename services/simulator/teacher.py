"""The teacher path: the reference length L* of an episode, in the agent's own action space.

The teacher flies 8-way planar moves of 5 m (ARCHITECTURE §3) from the start until it is within
``arrive_m`` (2.5 m) of the target: each step it takes the move that brings it closest; when no
single move gets closer (the 8-way lattice can leave it 2.5–2.7 m away), it takes the best pair of
moves. L* is the 2D length of that path (5 m per move), so an agent that flies exactly as well as the
teacher scores SPL = 1. See docs/metrics.md.
"""

from __future__ import annotations

import math
from itertools import product

from shared.geometry import Point2D
from shared.schemas.actions import MOVE_STEP_M, PLANAR_MOVES, Action

ARRIVE_M = 2.5
MAX_TEACHER_MOVES = 2000

_MOVES: tuple[tuple[Action, float, float], ...] = tuple((a, dx, dy) for a, (dx, dy) in PLANAR_MOVES.items())
_PAIRS = tuple(((a, b), ax + bx, ay + by) for (a, ax, ay), (b, bx, by) in product(_MOVES, _MOVES))


def teacher_actions(start: Point2D, target: Point2D, arrive_m: float = ARRIVE_M) -> list[Action]:
    """The planar moves of the teacher from ``start`` to within ``arrive_m`` of ``target``."""
    x, y = start
    tx, ty = target
    actions: list[Action] = []
    d = math.hypot(tx - x, ty - y)
    while d > arrive_m and len(actions) < MAX_TEACHER_MOVES:
        best = min(_MOVES, key=lambda m: math.hypot(tx - x - m[1], ty - y - m[2]))
        nd = math.hypot(tx - x - best[1], ty - y - best[2])
        if nd < d - 1e-9:
            actions.append(best[0])
            x, y, d = x + best[1], y + best[2], nd
            continue
        pair = min(_PAIRS, key=lambda p: math.hypot(tx - x - p[1], ty - y - p[2]))
        nd = math.hypot(tx - x - pair[1], ty - y - pair[2])
        if nd >= d - 1e-9:
            break
        actions.extend(pair[0])
        x, y, d = x + pair[1], y + pair[2], nd
    return actions


def teacher_path(start: Point2D, target: Point2D, arrive_m: float = ARRIVE_M) -> list[Point2D]:
    """The teacher's positions, start first."""
    pts = [Point2D(start.x, start.y)]
    for a in teacher_actions(start, target, arrive_m):
        dx, dy = PLANAR_MOVES[a]
        pts.append(Point2D(pts[-1].x + dx, pts[-1].y + dy))
    return pts


def reference_length(start: Point2D, target: Point2D, arrive_m: float = ARRIVE_M) -> float:
    """L*: the 2D length of the teacher path (metres); every planar move is exactly 5 m."""
    return MOVE_STEP_M * len(teacher_actions(start, target, arrive_m))
