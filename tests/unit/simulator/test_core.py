"""The in-process simulator: shared renderers, episode capacity, altitude override."""

from __future__ import annotations

import numpy as np
import pytest

from services.simulator.core import Simulator
from shared.errors import TooManyRequests
from shared.schemas.actions import Action
from shared.schemas.episode import SimEpisodeCreate


def test_interleaved_episodes_share_a_renderer_and_keep_their_frames(dataset):
    sim = Simulator(dataset)
    e1, e2 = dataset.episodes(map_name="synthetic_block_0")[:2]
    a = sim.create(SimEpisodeCreate(dataset_episode=e1.episode_id))
    b = sim.create(SimEpisodeCreate(dataset_episode=e2.episode_id))
    assert a.renderer is b.renderer
    sim.step(a.id, Action.NORTH)
    fa = a.frame().copy()
    sim.step(b.id, Action.SOUTH)
    fb = b.frame().copy()
    assert not np.array_equal(fa, fb)
    assert np.array_equal(a.frame(), fa)  # rendered again for a, not b's picture
    assert np.array_equal(b.frame(), fb)


def test_capacity_drops_finished_episodes_first(dataset):
    sim = Simulator(dataset, max_episodes=2)
    eid = dataset.episodes()[0].episode_id
    first = sim.create(SimEpisodeCreate(dataset_episode=eid))
    sim.create(SimEpisodeCreate(dataset_episode=eid))
    sim.step(first.id, Action.STOP)
    third = sim.create(SimEpisodeCreate(dataset_episode=eid))  # the finished one made room
    assert sim.count() == 2 and third.id != first.id
    with pytest.raises(TooManyRequests):
        sim.create(SimEpisodeCreate(dataset_episode=eid))


def test_altitude_override(dataset):
    sim = Simulator(dataset)
    e = dataset.episodes()[0]
    ep = sim.create(SimEpisodeCreate(dataset_episode=e.episode_id, altitude_m=100.0))
    assert ep.pose.z - ep.world.ground_level == pytest.approx(100.0)
    assert ep.frame().shape == (512, 512, 3)


def test_step_with_expect_step_is_idempotent_for_retries(dataset):
    from shared.errors import Conflict

    sim = Simulator(dataset)
    first = dataset.episodes(map_name="synthetic_block_0")[0]
    sim.create(SimEpisodeCreate(episode_id="idem", dataset_episode=first.episode_id))
    a = sim.step("idem", Action.NORTH, expect_step=1)
    again = sim.step("idem", Action.NORTH, expect_step=1)  # the reply was lost: same result, no second move
    assert again.step == a.step == 1 and again.pose == a.pose
    assert sim.step("idem", Action.EAST, expect_step=2).step == 2
    with pytest.raises(Conflict):
        sim.step("idem", Action.EAST, expect_step=5)
