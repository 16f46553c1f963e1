from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.simulator.dynamics import Geofence, apply_action
from shared.errors import InvalidInput
from shared.geometry import Bounds, Pose4D
from shared.schemas.actions import Action

FENCE = Geofence(Bounds(0.0, 0.0, 100.0, 100.0), ground_level=10.0)


def test_each_action():
    p = Pose4D(50.0, 50.0, 60.0, 0.0)
    assert apply_action(p, Action.NORTH, FENCE) == (Pose4D(50.0, 55.0, 60.0, 0.0), False)
    q, _ = apply_action(p, Action.SOUTHWEST, FENCE)
    assert math.isclose(q.x, 50 - 5 / math.sqrt(2)) and math.isclose(q.y, 50 - 5 / math.sqrt(2))
    q, _ = apply_action(p, Action.TURN_LEFT, FENCE)
    assert math.isclose(q.yaw, math.pi / 6) and q[:3] == p[:3]
    q, _ = apply_action(p, Action.TURN_RIGHT, FENCE)
    assert math.isclose(q.yaw, -math.pi / 6)
    assert apply_action(p, Action.ASCEND, FENCE)[0].z == 65.0
    assert apply_action(p, Action.DESCEND, FENCE)[0].z == 55.0
    assert apply_action(p, Action.STOP, FENCE) == (p, False)


def test_planar_moves_are_absolute_whatever_the_heading():
    p = Pose4D(50.0, 50.0, 60.0, 2.0)
    q, _ = apply_action(p, Action.EAST, FENCE)
    assert (q.x, q.y, q.yaw) == (55.0, 50.0, 2.0)


def test_fence_clamps_and_reports():
    q, fenced = apply_action(Pose4D(98.0, 50.0, 60.0, 0.0), Action.EAST, FENCE)
    assert fenced and q.x == 100.0
    q, fenced = apply_action(Pose4D(50.0, 50.0, 158.0, 0.0), Action.ASCEND, FENCE)
    assert fenced and q.z == 160.0  # ground 10 + 150
    q, fenced = apply_action(Pose4D(50.0, 50.0, 22.0, 0.0), Action.DESCEND, FENCE)
    assert fenced and q.z == 20.0  # ground 10 + 10


def test_check_rejects_outside_poses():
    with pytest.raises(InvalidInput, match="outside the map"):
        FENCE.check(Pose4D(-1.0, 5.0, 60.0, 0.0))
    with pytest.raises(InvalidInput, match="altitude"):
        FENCE.check(Pose4D(5.0, 5.0, 15.0, 0.0))


@settings(max_examples=200, deadline=None)
@given(
    st.floats(0, 100),
    st.floats(0, 100),
    st.floats(20, 160),
    st.floats(-math.pi, math.pi),
    st.lists(st.sampled_from(list(Action)), max_size=300),
)
def test_arbitrary_action_sequences_never_leave_the_fence(x, y, z, yaw, actions):
    pose = Pose4D(x, y, z, yaw)
    for a in actions:
        pose, _ = apply_action(pose, a, FENCE)
        assert FENCE.contains(pose)
        assert -math.pi <= pose.yaw < math.pi
