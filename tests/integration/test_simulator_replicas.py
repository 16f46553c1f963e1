"""Simulator replicas on one real PostgreSQL server (issue 21 item 1, the simulator's part, core only).

Two :class:`Simulator` objects with their own :class:`SimLog` on one database stand for two replicas:
an episode is one replica's at a time; when its owner stops (its lease lapses) the other re-creates
it from the log and re-applies the actions, and the run goes on exactly as on a single undisturbed
simulator (poses with GPS noise, metrics and the frame); the replica that lost it cannot move it.
Not covered here: the service processes (the lifespan does not build a SimLog yet) and the Zenoh
step RPC with two replicas answering.
"""

from __future__ import annotations

from collections.abc import Iterator

import psycopg
import pytest

from services.simulator.core import Simulator
from services.simulator.durable import SimLog
from services.simulator.synth.generate import SyntheticDataset
from shared.errors import NotFound
from shared.pglease import NotOwner
from shared.schemas.actions import Action
from shared.schemas.episode import SimEpisodeCreate
from tests.support.postgres import Cluster, throwaway_cluster, unavailable_reason

pytestmark = [pytest.mark.integration]

ACTIONS = [Action.NORTH, Action.TURN_LEFT, Action.EAST, Action.ASCEND, Action.NORTHEAST, Action.TURN_RIGHT]


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    if (why := unavailable_reason()) is not None:
        pytest.skip(why)
    with throwaway_cluster() as c:
        yield c


@pytest.fixture(scope="module")
def dataset() -> SyntheticDataset:
    return SyntheticDataset(seed=11, blocks=1, size_m=300.0, mpp=0.25, sizes_path=None)


def request(dataset: SyntheticDataset) -> SimEpisodeCreate:
    first = dataset.episodes()[0]
    return SimEpisodeCreate(
        episode_id="run-1", dataset_episode=first.episode_id, gps_noise_m=2.0, seed=5, image_size=128, max_steps=40
    )


def lapse(dsn: str, owner: str) -> None:
    """What the owner's death does to its leases once they run out (no renewal comes)."""
    with psycopg.connect(dsn, autocommit=True) as conn:
        conn.execute("UPDATE sim_leases SET lease_until = 0 WHERE owner = %s", (owner,))


def test_an_episode_moves_to_another_replica_and_goes_on_as_undisturbed(cluster, dataset):
    dsn = cluster.create_database("sim1")
    single = Simulator(dataset, frame_noise_sigma=3.0)
    a = Simulator(dataset, frame_noise_sigma=3.0, durable=SimLog(dsn, "s-a", lease_s=60))
    b = Simulator(dataset, frame_noise_sigma=3.0, durable=SimLog(dsn, "s-b", lease_s=60))
    try:
        single.create(request(dataset))
        a.create(request(dataset))
        undisturbed = [single.step("run-1", act) for act in ACTIONS]
        got = [a.step("run-1", act) for act in ACTIONS[:3]]
        with pytest.raises(NotOwner, match="owned by simulator replica 's-a'"):
            b.get("run-1")  # one owner at a time
        lapse(dsn, "s-a")
        got += [b.step("run-1", act) for act in ACTIONS[3:]]  # b re-creates it and replays 3 actions
        assert [r.model_dump() for r in got] == [r.model_dump() for r in undisturbed]
        assert b.get("run-1").metrics() == single.get("run-1").metrics()
        assert (b.get("run-1").frame().copy() == single.get("run-1").frame()).all()
        with pytest.raises(NotOwner):  # a still thinks it holds the lease: the log refuses its step
            a.step("run-1", Action.NORTH)
        assert b.get("run-1").step == len(ACTIONS)  # ... and nothing moved
        with pytest.raises(NotOwner):
            a.get("run-1")
    finally:
        for sim in (a, b):
            assert sim.durable is not None
            sim.durable.close()


def test_a_handed_back_episode_is_taken_on_at_once_and_a_retry_is_answered_not_replayed(cluster, dataset):
    dsn = cluster.create_database("sim2")
    a = Simulator(dataset, durable=SimLog(dsn, "s-a", lease_s=600))
    b = Simulator(dataset, durable=SimLog(dsn, "s-b", lease_s=600))
    try:
        a.create(request(dataset))
        first = a.step("run-1", Action.NORTH, expect_step=1)
        assert a.durable is not None
        a.durable.release_all()  # a graceful stop: no waiting for the ten-minute lease
        again = b.step("run-1", Action.NORTH, expect_step=1)  # the retry of a lost reply
        assert again.model_dump() == first.model_dump() and b.get("run-1").step == 1
        assert b.step("run-1", Action.NORTH, expect_step=2).step == 2
        b.delete("run-1")
        with pytest.raises(NotFound):  # deleted under b's lease: a finds nothing it may rebuild
            a.get("run-1")
    finally:
        for sim in (a, b):
            assert sim.durable is not None
            sim.durable.close()
