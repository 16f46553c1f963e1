"""Hand-computed trajectories for NE, SR, OSR, SPL (ARCHITECTURE §3; docs/metrics.md)."""

from __future__ import annotations

import math

import pytest

from services.simulator.measures import EpisodeTrack, Measurements
from shared.errors import ConfigError
from shared.geometry import Point2D, Pose4D


def run(target, poses, *, lstar, done=True, stopped=True):
    track = EpisodeTrack(Point2D(*target), lstar, [Pose4D(poses[0][0], poses[0][1], 50.0, 0.0)])
    m = Measurements()
    m.reset(track)
    for p in poses[1:]:
        track.poses.append(Pose4D(p[0], p[1], 50.0, 0.0))
        m.update(track)
    track.done, track.stopped = done, stopped
    m.update(track)
    return m.metrics(track)


def test_straight_success_spl_is_one():
    # start 30 m south of the target, fly 2 × 5 m north then stop at 20 m: success, L = L* = 10
    r = run((0, 30), [(0, 0), (0, 5), (0, 10)], lstar=10.0)
    assert r.ne == pytest.approx(20.0)
    assert r.success and r.oracle_success
    assert r.path_length == pytest.approx(10.0)
    assert r.spl == pytest.approx(1.0)
    assert r.steps == 2
    assert r.distances == [30.0, 25.0, 20.0]


def test_path_length_includes_the_first_move():
    """The reference code's pose log starts after the first move, so its L misses 5 m here."""
    r = run((0, 30), [(0, 0), (0, 5), (0, 10), (0, 15)], lstar=10.0)
    assert r.path_length == pytest.approx(15.0)  # reference code: 10.0
    assert r.spl == pytest.approx(10.0 / 15.0)  # reference code: 10/max(10, 10) = 1.0


def test_oracle_success_counts_the_start_pose():
    """Start within 20 m, fly away, stop far: OSR true (the reference code, without the start, says false)."""
    r = run((0, 0), [(0, 15), (0, 20), (0, 25), (0, 30)], lstar=0.0)
    assert r.oracle_success
    assert not r.success
    assert r.ne == pytest.approx(30.0)
    assert r.spl == 0.0


def test_success_needs_the_episode_to_be_over():
    r = run((0, 10), [(0, 0), (0, 5)], lstar=5.0, done=False, stopped=False)
    assert r.ne == pytest.approx(5.0)
    assert not r.success and r.oracle_success and not r.done
    r = run((0, 10), [(0, 0), (0, 5)], lstar=5.0, done=True, stopped=False)  # step limit reached
    assert r.success and not r.stopped


def test_success_threshold_is_inclusive_and_two_dimensional():
    r = run((20.0, 0.0), [(0, 0)], lstar=20.0)  # exactly 20 m: success (≤)
    assert r.success
    r = run((20.001, 0.0), [(0, 0)], lstar=20.0)
    assert not r.success


def test_spl_uses_reference_length_not_straight_line():
    # target 50 m north-east of the start; L* = 50 (10 diagonal teacher moves); the agent flies N then E
    poses = [(0, 0)] + [(0, 5 * k) for k in range(1, 8)] + [(5 * k, 35) for k in range(1, 8)]
    r = run((35.355, 35.355), poses, lstar=50.0)
    assert r.path_length == pytest.approx(70.0)
    assert r.success
    assert r.spl == pytest.approx(50.0 / 70.0)
    assert r.start_distance == pytest.approx(math.hypot(35.355, 35.355))


def test_zero_reference_length_gives_spl_equal_to_success():
    r = run((0, 0), [(0, 0)], lstar=0.0)
    assert r.success and r.spl == 1.0


def test_measure_dependencies_are_checked():
    with pytest.raises(ConfigError, match="needs"):
        Measurements(["spl", "success"])
