from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from services.orchestrator.control import ARRIVAL_M, path_to, steps_needed
from shared.geometry import Bounds
from shared.schemas import PLANAR_MOVES, Action

coord = st.floats(-300, 300, allow_nan=False)


def fly(x: float, y: float, actions: list[Action]) -> tuple[float, float]:
    for a in actions:
        if a in PLANAR_MOVES:
            dx, dy = PLANAR_MOVES[a]
            x, y = x + dx, y + dy
    return x, y


@given(coord, coord, coord, coord)
def test_path_arrives_within_half_a_move_and_stops(x, y, tx, ty):
    actions = path_to(x, y, tx, ty, limit=1000)
    assert actions[-1] is Action.STOP
    fx, fy = fly(x, y, actions)
    # 8 moves of 5 m can always improve while the target is farther than 2.5 m / cos(22.5°)
    assert math.hypot(tx - fx, ty - fy) <= ARRIVAL_M / math.cos(math.pi / 8) + 1e-6
    assert len(actions) - 1 <= steps_needed(x, y, tx, ty) + 1


def test_limit_is_respected_and_target_clamped_into_bounds():
    assert len(path_to(0, 0, 500, 0, limit=7)) == 7
    b = Bounds(0, 0, 100, 100)
    actions = path_to(50, 50, 500, 50, limit=1000, bounds=b)
    fx, _ = fly(50, 50, actions)
    assert fx <= 100 + ARRIVAL_M


def test_already_there_just_stops():
    assert path_to(10, 10, 11, 10, limit=10) == [Action.STOP]
