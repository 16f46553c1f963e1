from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from services.simulator.teacher import ARRIVE_M, reference_length, teacher_actions, teacher_path
from shared.geometry import Point2D

coord = st.floats(-400, 400, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(coord, coord, coord, coord)
def test_teacher_arrives_within_2_5_m_with_5_m_moves(sx, sy, tx, ty):
    start, target = Point2D(sx, sy), Point2D(tx, ty)
    path = teacher_path(start, target)
    end = path[-1]
    assert math.hypot(end.x - tx, end.y - ty) <= ARRIVE_M
    straight = math.hypot(tx - sx, ty - sy)
    lstar = reference_length(start, target)
    assert math.isclose(lstar, 5.0 * len(teacher_actions(start, target)), abs_tol=1e-6)
    # never shorter than the straight line minus the arrival radius; the 8-way lattice costs ≤ ~8 %
    assert lstar >= straight - ARRIVE_M - 1e-9
    assert lstar <= 1.083 * straight + 15.0


def test_teacher_examples():
    assert reference_length(Point2D(0, 0), Point2D(0, 1)) == 0.0  # already there
    assert reference_length(Point2D(0, 0), Point2D(0, 50)) == 50.0  # ten moves north
    assert reference_length(Point2D(0, 0), Point2D(35.355, 35.355)) == 50.0  # ten moves north-east
