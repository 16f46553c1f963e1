"""Memory replicas on one real PostgreSQL server (issue 21 item 1, memory's part).

The leases and the fence on the database itself (two replicas never both extend one episode's log),
then memory services as real processes: one is killed (-9) mid-episode and another takes the
episode on once its lease lapses, rebuilt from the shared log, and ends exactly as an undisturbed
single replica (SQLite) given the same batches; one stopped gracefully hands its episode over at once.
"""

from __future__ import annotations

import asyncio
import signal
import threading
import time
from collections.abc import Iterator

import pytest

from services.memory.ownership import NotOwner
from services.memory.pgstore import PgStore
from services.memory.toyscene import batch, lawnmower, toy_city
from shared import topics
from shared.bus import Bus, Subscription
from shared.clients.memory import MemoryClient
from shared.errors import Conflict, Unavailable
from shared.schemas import AppliedAck, DetectionBatch
from shared.schemas.memory import MemoryEpisodeInit
from tests.support.postgres import Cluster, throwaway_cluster, unavailable_reason
from tests.support.procs import ServiceProcess

pytestmark = [pytest.mark.integration, pytest.mark.anyio]

SCENE = toy_city(7, lots=2, n_rows=2, per_row=6)
POSES = lawnmower(SCENE, stride=50.0)
INIT = MemoryEpisodeInit(priors=SCENE.priors)
_counter = iter(range(10_000))


def batches(episode: str, n: int) -> list[DetectionBatch]:
    return [batch(episode, k, SCENE.objects, POSES[k]) for k in range(n)]


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    if (why := unavailable_reason()) is not None:
        pytest.skip(why)
    with throwaway_cluster() as c:
        yield c


@pytest.fixture
def dsn(cluster: Cluster) -> str:
    return cluster.create_database(f"memory{next(_counter)}")


def replica(router, tmp_path, dsn: str, owner: str, lease_s: float, *, advertise: bool = False) -> ServiceProcess:
    env = {
        "GEONAV_MEMORY_DATABASE_URL": dsn,
        "GEONAV_MEMORY_OWNER_ID": owner,
        "GEONAV_MEMORY_LEASE_S": str(lease_s),
        "GEONAV_MEMORY_SNAPSHOT_EVERY": "3",
    }
    proc = ServiceProcess("memory", router.endpoint, data_dir=tmp_path / owner, env=env)
    if advertise:  # the port is chosen before the start: the replica can say where it answers
        proc.env["GEONAV_MEMORY_ADVERTISE_URL"] = proc.url
    return proc.start()


async def snapshot_of(mc: MemoryClient, episode: str) -> tuple[str, str]:
    view = await mc.hsg(episode, polygons=True, embeddings=True)
    layers = await mc.scm_layers(episode)
    return view.model_dump_json(), layers.model_dump_json()


async def apply_when_owned(mc: MemoryClient, b: DetectionBatch, timeout: float = 60.0) -> AppliedAck:
    """Post the batch until this replica owns the episode (409 while another's lease runs)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return await mc.apply_detections(b)
        except Conflict as exc:
            assert "owned by memory replica" in exc.message, exc.message
            assert time.monotonic() < deadline, f"never took the episode over: {exc.message}"
            await asyncio.sleep(0.2)


async def publish_until_acked(bus: Bus, sub: Subscription, b: DetectionBatch, timeout: float = 60.0) -> AppliedAck:
    """Publish the batch until its step is acknowledged (by whichever replica owns the episode)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        await bus.put(topics.detections(b.episode_id), b.to_bytes())
        try:
            while True:
                # a fresh iterator per read: a timeout finalises the one it cancels
                msg = await asyncio.wait_for(sub.__aiter__().__anext__(), 1.0)
                ack = AppliedAck.from_bytes(msg.payload)
                if ack.step == b.step:
                    return ack
        except TimeoutError:
            continue
    raise AssertionError(f"step {b.step} never acknowledged")


def test_a_lease_is_one_replicas_and_the_log_refuses_the_other(dsn):
    a, b = PgStore(dsn, "m-a"), PgStore(dsn, "m-b")
    try:
        assert a.acquire("ep", 60) == 0
        with pytest.raises(NotOwner) as refused:
            b.acquire("ep", 60)
        assert refused.value.owner == "m-a" and refused.value.left_s > 30
        with pytest.raises(NotOwner):
            b.put_episode("ep", INIT.to_bytes(), "h", 1)
        a.put_episode("ep", INIT.to_bytes(), "h", 1)
        a.append_batch("ep", 0, b"{}")
        assert a.acquire("ep", 60) == 0  # renewing one's own lease keeps the epoch
        assert a.renew(-1, {"ep"}) == ["ep"]  # a stalls: its lease lapses ...
        assert b.acquire("ep", 60) == 1  # ... and b takes the episode on: another epoch
        with pytest.raises(NotOwner):
            a.append_batch("ep", 1, b"{}")  # the stalled replica cannot extend the log
        assert a.renew(60, {"ep"}) == []  # and learns it lost the episode
        b.append_batch("ep", 1, b'{"by": "b"}')
        assert list(a.batches("ep")) == [b"{}", b'{"by": "b"}']
        b.release("ep")
        assert a.acquire("ep", 60) == 2
    finally:
        a.close()
        b.close()


def test_replicas_that_find_a_lease_lapsed_together_take_it_once(dsn):
    stores = [PgStore(dsn, f"m-{k}") for k in range(4)]
    try:
        stores[0].acquire("ep", -1)  # held by a replica that died
        won: list[str] = []
        start = threading.Barrier(3)

        def take(s: PgStore) -> None:
            start.wait()
            try:
                s.acquire("ep", 60)
                won.append(s.owner)
            except NotOwner:
                pass

        threads = [threading.Thread(target=take, args=(s,)) for s in stores[1:]]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        assert len(won) == 1
    finally:
        for s in stores:
            s.close()


async def test_a_killed_replicas_episode_moves_and_ends_as_undisturbed(router, tmp_path, dsn):
    todo = batches("ep1", 8)
    single = ServiceProcess("memory", router.endpoint, data_dir=tmp_path / "single").start()
    a = replica(router, tmp_path, dsn, "m-a", lease_s=2.0)
    b = replica(router, tmp_path, dsn, "m-b", lease_s=2.0)
    try:
        async with MemoryClient(single.url) as ref, MemoryClient(a.url) as ma, MemoryClient(b.url) as mb:
            await ref.init_episode("ep1", INIT)
            assert (await ma.init_episode("ep1", INIT)).created
            for x in todo:
                await ref.apply_detections(x)
            for x in todo[:5]:
                await ma.apply_detections(x)
            with pytest.raises(Conflict, match="owned by memory replica 'm-a'"):
                await mb.summary("ep1")  # one owner at a time: b does not answer for a's episode
            a.kill()  # -9: no lease handed back
            first = await apply_when_owned(mb, todo[5])
            assert first.step == 5 and not first.duplicate and not first.buffered
            for x in todo[6:]:
                await mb.apply_detections(x)
            assert (await mb.summary("ep1")).last_applied_step == 7
            assert await snapshot_of(mb, "ep1") == await snapshot_of(ref, "ep1")
    finally:
        for p in (single, a, b):
            p.stop()


async def test_a_gracefully_stopped_replica_hands_its_episode_over_at_once(router, tmp_path, dsn):
    todo = batches("ep2", 4)
    # ten-minute leases: only the hand-back lets b take the episode during the test
    a = replica(router, tmp_path, dsn, "m-a", lease_s=600.0)
    b = replica(router, tmp_path, dsn, "m-b", lease_s=600.0)
    try:
        async with MemoryClient(a.url) as ma, MemoryClient(b.url) as mb:
            await ma.init_episode("ep2", INIT)
            for x in todo[:2]:
                await ma.apply_detections(x)
            a.signal(signal.SIGTERM)
            await asyncio.to_thread(a.proc.wait, 60)
            ack = await mb.apply_detections(todo[2])  # no 409: the lease was handed back
            assert ack.step == 2 and not ack.duplicate
            assert (await mb.summary("ep2")).last_applied_step == 2
    finally:
        a.stop()
        b.stop()


async def test_on_the_bus_only_the_owner_takes_a_batch_and_another_takes_over(router, bus_settings, tmp_path, dsn):
    """Detections reach every replica; the owner logs and acknowledges them, the other drops them
    (counted ``not_owner``) until the owner dies, then takes the episode on at the next batch."""
    todo = batches("ep3", 6)
    single = ServiceProcess("memory", router.endpoint, data_dir=tmp_path / "single").start()
    try:  # the undisturbed run first, and off the bus: its acks would be taken for the replicas'
        async with MemoryClient(single.url) as ref:
            await ref.init_episode("ep3", INIT)
            for x in todo:
                await ref.apply_detections(x)
            undisturbed = await snapshot_of(ref, "ep3")
    finally:
        single.stop()
    a = replica(router, tmp_path, dsn, "m-a", lease_s=2.0)
    b = replica(router, tmp_path, dsn, "m-b", lease_s=2.0)
    bus = await Bus.open(bus_settings, "memory-replicas-test")
    try:
        sub = bus.subscribe(topics.applied("ep3"))
        async with MemoryClient(a.url) as ma, MemoryClient(b.url) as mb:
            await ma.init_episode("ep3", INIT)
            for x in todo[:3]:
                assert not (await publish_until_acked(bus, sub, x)).duplicate
            assert (await ma.summary("ep3")).last_applied_step == 2
            a.kill()
            for x in todo[3:]:
                assert not (await publish_until_acked(bus, sub, x)).duplicate
            assert await snapshot_of(mb, "ep3") == undisturbed
            assert 'reason="not_owner"}' in (await asyncio.to_thread(_metrics, b.url))
    finally:
        await bus.close()
        a.stop()
        b.stop()


def _metrics(url: str) -> str:
    import httpx

    return httpx.get(f"{url}/metrics", timeout=10).text


async def test_any_replica_answers_for_any_episode_by_forwarding_to_its_owner(router, tmp_path, dsn):
    """Behind one Service: b forwards the asks for a's episode to a (its advertised URL), a's answer
    comes back unchanged; once a is dead b answers 503 until a's lease lapses, then takes it on."""
    todo = batches("ep4", 6)
    a = replica(router, tmp_path, dsn, "m-a", lease_s=2.0, advertise=True)
    b = replica(router, tmp_path, dsn, "m-b", lease_s=2.0, advertise=True)
    try:
        async with MemoryClient(a.url) as ma, MemoryClient(b.url) as mb:
            assert (await mb.init_episode("ep4", INIT)).created  # b owns ep4 now ...
            for x in todo[:3]:
                await ma.apply_detections(x)  # ... and a forwards every batch to it
            assert (await ma.summary("ep4")).last_applied_step == 2
            assert await snapshot_of(ma, "ep4") == await snapshot_of(mb, "ep4")
            assert "ep4" in await mb.list_episodes() and "ep4" not in await ma.list_episodes()
            b.kill()
            deadline = time.monotonic() + 60
            while True:  # 503 while b's lease runs (its URL does not answer), then a takes it on
                try:
                    ack = await ma.apply_detections(todo[3])
                    break
                except Unavailable as exc:
                    assert "does not answer" in exc.message, exc.message
                    assert time.monotonic() < deadline, exc.message
                    await asyncio.sleep(0.2)
            assert ack.step == 3 and not ack.duplicate
            assert (await ma.summary("ep4")).last_applied_step == 3
    finally:
        a.stop()
        b.stop()
