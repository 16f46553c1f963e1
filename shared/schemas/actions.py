"""The 13-action space of the paper (ARCHITECTURE §3)."""

from __future__ import annotations

import math
from enum import StrEnum


class Action(StrEnum):
    STOP = "stop"
    NORTH = "north"
    NORTHEAST = "northeast"
    EAST = "east"
    SOUTHEAST = "southeast"
    SOUTH = "south"
    SOUTHWEST = "southwest"
    WEST = "west"
    NORTHWEST = "northwest"
    TURN_LEFT = "turn_left"
    TURN_RIGHT = "turn_right"
    ASCEND = "ascend"
    DESCEND = "descend"


MOVE_STEP_M = 5.0
TURN_STEP_RAD = math.pi / 6
CLIMB_STEP_M = 5.0
MAX_STEPS = 200
DEFAULT_ALTITUDE_M = 50.0
SUCCESS_DISTANCE_M = 20.0

_D = MOVE_STEP_M / math.sqrt(2.0)
#: World displacement (east, north) in metres of each planar move.
PLANAR_MOVES: dict[Action, tuple[float, float]] = {
    Action.NORTH: (0.0, MOVE_STEP_M),
    Action.NORTHEAST: (_D, _D),
    Action.EAST: (MOVE_STEP_M, 0.0),
    Action.SOUTHEAST: (_D, -_D),
    Action.SOUTH: (0.0, -MOVE_STEP_M),
    Action.SOUTHWEST: (-_D, -_D),
    Action.WEST: (-MOVE_STEP_M, 0.0),
    Action.NORTHWEST: (-_D, _D),
}
YAW_DELTAS: dict[Action, float] = {Action.TURN_LEFT: TURN_STEP_RAD, Action.TURN_RIGHT: -TURN_STEP_RAD}
CLIMB_DELTAS: dict[Action, float] = {Action.ASCEND: CLIMB_STEP_M, Action.DESCEND: -CLIMB_STEP_M}

#: Planar move whose direction is nearest to each 8-way compass name.
COMPASS_ACTIONS: dict[str, Action] = {a.value: a for a in PLANAR_MOVES}


def opposite(action: Action) -> Action | None:
    """The planar move that undoes ``action`` (None for non-planar actions)."""
    if action not in PLANAR_MOVES:
        return None
    dx, dy = PLANAR_MOVES[action]
    for other, (ox, oy) in PLANAR_MOVES.items():
        if math.isclose(ox, -dx, abs_tol=1e-9) and math.isclose(oy, -dy, abs_tol=1e-9):
            return other
    return None
