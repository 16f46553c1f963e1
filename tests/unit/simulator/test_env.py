from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from services.simulator.env import ACTIONS, GeoNavEnv
from services.simulator.teacher import teacher_actions
from shared.errors import InvalidInput
from shared.schemas.actions import Action


def test_passes_the_gymnasium_checker(dataset):
    check_env(GeoNavEnv(dataset, image_size=64), skip_render_check=True)


def test_same_seed_same_observation(dataset):
    env = GeoNavEnv(dataset, image_size=64)
    a, ia = env.reset(seed=123)
    b, ib = env.reset(seed=123)
    assert ia["episode_id"] == ib["episode_id"]
    assert np.array_equal(a["rgb"], b["rgb"]) and np.array_equal(a["pose"], b["pose"])
    eid = dataset.episodes()[0].episode_id
    _, ic = env.reset(seed=5, options={"episode_id": eid})
    assert ic["episode_id"] == eid and ic["instruction"]


def test_stop_terminates_and_the_teacher_succeeds(dataset):
    e = dataset.episodes()[0]
    env = GeoNavEnv(dataset, image_size=64)
    env.reset(seed=0, options={"episode_id": e.episode_id})
    total = 0.0
    for a in teacher_actions(e.start_pose.xy, e.target_position):
        _, r, term, trunc, _ = env.step(ACTIONS.index(a))
        total += r
        assert not term and not trunc
    _, r, term, trunc, info = env.step(ACTIONS.index(Action.STOP))
    assert term and not trunc
    assert info["metrics"]["success"] and info["metrics"]["spl"] == pytest.approx(1.0)
    assert r == pytest.approx(10.0)
    assert total == pytest.approx(info["metrics"]["start_distance"] - info["metrics"]["ne"])


def test_step_limit_truncates(dataset):
    env = GeoNavEnv(dataset, image_size=32, max_steps=3)
    env.reset(seed=1)
    flags = [env.step(ACTIONS.index(Action.TURN_LEFT))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]


def test_bad_use(dataset):
    env = GeoNavEnv(dataset, image_size=32)
    with pytest.raises(InvalidInput, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(InvalidInput, match=r"0\.\.12"):
        env.step(13)
    with pytest.raises(InvalidInput, match="unknown episode"):
        env.reset(options={"episode_id": "nope:1:2"})
