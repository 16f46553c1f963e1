"""Step ordering, duplicates, buffering, durability before the ack, the apply after it, and recovery."""

from __future__ import annotations

import asyncio
import threading

import pytest
from prometheus_client import CollectorRegistry

from services.memory.manager import EpisodeManager
from services.memory.metrics import MemoryMetrics
from services.memory.store import AsyncStore
from services.memory.toyscene import batch, lawnmower, toy_city
from shared.errors import Conflict, InvalidInput, NotFound, TooManyRequests, Unavailable
from shared.schemas import AppliedAck, DetectionBatch
from shared.schemas.memory import MemoryEpisodeInit
from shared.schemas.query import QueryRequest, QueryResult
from shared.settings.memory import MemorySettings

pytestmark = pytest.mark.anyio

SCENE = toy_city(2, lots=2, n_rows=2, per_row=6)
POSES = lawnmower(SCENE, stride=60.0)
INIT = MemoryEpisodeInit(priors=SCENE.priors)


class RecordingAcks:
    """Records acks and checks, at publish time, that the step is already in the database."""

    def __init__(self) -> None:
        self.acks: list[AppliedAck] = []
        self.tokens: list[str | None] = []  # the run token each ack went out with
        self.store: AsyncStore | None = None
        self.event = asyncio.Event()

    async def publish(self, ack: AppliedAck, run_token: str | None = None) -> None:
        if self.store is not None and not ack.duplicate:
            steps = [DetectionBatch.from_bytes(raw).step for raw in self.store.store.batches(ack.episode_id)]
            assert ack.step in steps, "acknowledged before the commit"
        self.acks.append(ack)
        self.tokens.append(run_token)
        self.event.set()


def b(step: int, episode: str = "e1"):
    return batch(episode, step, SCENE.objects, POSES[step % len(POSES)])


async def make(tmp_path, **settings) -> tuple[EpisodeManager, RecordingAcks, AsyncStore]:
    s = MemorySettings(data_dir=tmp_path, **settings)
    store = await AsyncStore.open(s.resolved_db_path())
    acks = RecordingAcks()
    acks.store = store
    m = EpisodeManager(store, s, MemoryMetrics(CollectorRegistry()), acks)
    await m.restore()
    return m, acks, store


async def test_in_order_steps_are_committed_then_acknowledged(tmp_path):
    m, acks, store = await make(tmp_path)
    summary = await m.create("e1", INIT)
    assert summary.created and summary.next_step == 0
    for k in range(3):
        ack = await m.submit(b(k))
        assert (ack.step, ack.duplicate, ack.buffered) == (k, False, False)
    assert [a.step for a in acks.acks] == [0, 1, 2]
    assert m.summary("e1").last_applied_step == 2
    await store.close()


async def test_future_steps_wait_for_the_gap_and_acks_stay_in_order(tmp_path):
    m, acks, store = await make(tmp_path)
    await m.create("e1", INIT)
    assert (await m.submit(b(2))).buffered
    assert (await m.submit(b(1))).buffered
    assert acks.acks == [] and m.summary("e1").buffered_steps == [1, 2]
    await m.submit(b(0))
    assert [a.step for a in acks.acks] == [0, 1, 2]
    assert m.summary("e1").next_step == 3 and m.summary("e1").buffered_steps == []
    await store.close()


async def test_a_duplicate_is_reacknowledged_and_changes_nothing(tmp_path):
    m, acks, store = await make(tmp_path)
    await m.create("e1", INIT)
    await m.submit(b(0))
    await m.submit(b(1))
    before = m.get("e1").memory.hsg().model_dump_json()
    ack = await m.submit(b(0))
    assert ack.duplicate and acks.acks[-1].duplicate
    assert m.get("e1").memory.hsg().model_dump_json() == before
    assert len(list(store.store.batches("e1"))) == 2
    await store.close()


async def test_unknown_episodes_and_bad_poses(tmp_path):
    m, _, store = await make(tmp_path)
    with pytest.raises(NotFound):
        await m.submit(b(0, "nope"))
    await m.create("e1", INIT)
    bad = b(0)
    bad.pose = (10.0, 10.0, -1.0, 0.0)  # validated on assignment
    with pytest.raises(InvalidInput, match="above the ground"):
        await m.submit(bad)
    await m.create("e3", MemoryEpisodeInit(priors=SCENE.priors, first_step=1))
    with pytest.raises(InvalidInput, match="before the episode's first step"):
        await m.submit(b(0, "e3"))
    assert (await m.submit(b(1, "e3"))).step == 1
    await store.close()


async def test_init_is_idempotent_and_conflicting_priors_are_refused(tmp_path):
    m, _, store = await make(tmp_path)
    assert (await m.create("e1", INIT)).created
    await m.submit(b(0))
    again = await m.create("e1", INIT)
    assert not again.created and again.last_applied_step == 0
    with pytest.raises(Conflict):
        await m.create("e1", MemoryEpisodeInit(priors=SCENE.priors, hsg_enabled=False))
    await m.delete("e1")
    with pytest.raises(NotFound):
        m.get("e1")
    assert (await m.create("e1", INIT)).created
    await store.close()


async def test_the_future_buffer_is_bounded(tmp_path):
    m, _, store = await make(tmp_path, max_buffered_steps=2)
    await m.create("e1", INIT)
    await m.submit(b(3))
    await m.submit(b(4))
    with pytest.raises(TooManyRequests):
        await m.submit(b(5))
    await store.close()


async def test_a_failed_commit_leaves_no_trace_in_memory(tmp_path, monkeypatch):
    m, acks, store = await make(tmp_path)
    await m.create("e1", INIT)
    await m.submit(b(0))
    before = m.get("e1").memory.hsg().model_dump_json()
    real = store.store.append_batch

    def broken(*args: object) -> None:
        raise Unavailable("disk full")

    monkeypatch.setattr(store.store, "append_batch", broken)
    with pytest.raises(Unavailable):
        await m.submit(b(1))
    assert m.summary("e1").next_step == 1  # reloaded from the store: step 1 never happened
    assert m.get("e1").memory.hsg().model_dump_json() == before
    assert [a.step for a in acks.acks] == [0]
    monkeypatch.setattr(store.store, "append_batch", real)
    assert (await m.submit(b(1))).step == 1
    await store.close()


async def test_a_new_manager_restores_every_episode(tmp_path):
    m, _, store = await make(tmp_path, snapshot_every=2)
    await m.create("e1", INIT)
    await m.create("e2", INIT)
    for k in range(5):
        await m.submit(b(k))
    await m.submit(b(0, "e2"))
    views = {e: m.get(e).memory.hsg(polygons=True).model_dump_json() for e in ("e1", "e2")}
    layers = m.get("e1").memory.layers(2.0)
    await store.close()
    m2, _, store2 = await make(tmp_path, snapshot_every=2)
    assert m2.episode_ids() == ["e1", "e2"]
    assert {e: m2.get(e).memory.hsg(polygons=True).model_dump_json() for e in ("e1", "e2")} == views
    assert m2.get("e1").memory.layers(2.0) == layers
    assert m2.summary("e1").next_step == 5
    await store2.close()


async def test_the_ack_goes_out_before_the_apply_and_reads_wait_for_it(tmp_path):
    m, acks, store = await make(tmp_path)
    await m.create("e1", INIT)
    await m.submit(b(0))
    acks.event.clear()
    task = asyncio.create_task(m.submit(b(1)))
    await acks.event.wait()  # step 1 acknowledged (and logged): a read now must see it applied
    await m.settled("e1")
    assert m.summary("e1").last_applied_step == 1
    ack = await task
    assert ack.objects_total == len(m.get("e1").memory.graph.objects)
    await store.close()


async def test_a_batch_the_graph_cannot_take_is_kept_without_its_detections(tmp_path, monkeypatch):
    m, acks, store = await make(tmp_path)
    await m.create("e1", INIT)
    await m.submit(b(0))
    mem = m.get("e1").memory
    real = mem.graph.apply

    def broken(*args: object) -> None:
        raise RuntimeError("a bug in the merge")

    monkeypatch.setattr(mem.graph, "apply", broken)
    await m.submit(b(1))  # acknowledged, so kept: the episode goes on
    assert [a.step for a in acks.acks] == [0, 1]
    assert m.summary("e1").next_step == 2
    monkeypatch.setattr(mem.graph, "apply", real)
    await m.submit(b(2))
    view = m.get("e1").memory.hsg(polygons=True).model_dump_json()
    await store.close()
    m2, _, store2 = await make(tmp_path)
    assert m2.get("e1").memory.hsg(polygons=True).model_dump_json() == view  # the replay agrees
    assert m2.summary("e1").next_step == 3
    await store2.close()


async def test_snapshots_follow_the_apply_and_recovery_replays_the_rest(tmp_path):
    m, _, store = await make(tmp_path, snapshot_every=3)
    await m.create("e1", INIT)
    for k in range(7):
        await m.submit(b(k))
    row = store.store.episode("e1")
    assert row is not None and row.snapshot_step == 5  # after steps 2 and 5
    view = m.get("e1").memory.hsg(polygons=True).model_dump_json()
    await store.close()
    m2, _, store2 = await make(tmp_path, snapshot_every=3)
    assert m2.get("e1").memory.hsg(polygons=True).model_dump_json() == view
    assert m2.summary("e1").next_step == 7
    await store2.close()


async def test_a_query_on_a_large_graph_runs_off_the_event_loop(tmp_path, monkeypatch):
    """The loop keeps running while a query computes: here it is what releases the query."""
    m, _, store = await make(tmp_path, inline_query_objects=0)
    await m.create("e1", INIT)
    await m.submit(b(0))
    mem = m.get("e1").memory
    real, gate, waited = mem.query, threading.Event(), []

    def gated(req: QueryRequest) -> QueryResult:
        waited.append(gate.wait(5.0))  # False if the loop itself were stuck in here
        return real(req)

    monkeypatch.setattr(mem, "query", gated)
    task = asyncio.create_task(
        m.query(
            "e1", QueryRequest.model_validate({"chain": [{"method": "get_geonode_by_name", "args": ["Lot A Parking"]}]})
        )
    )
    await asyncio.sleep(0)
    gate.set()
    await task
    assert waited == [True]
    await store.close()


async def test_take_acknowledges_without_waiting_for_the_apply_and_other_episodes_go_on(tmp_path, monkeypatch):
    """The bus consumer calls take(): with one episode's apply stuck, step 0 is acknowledged at once,
    step 1 is logged but its ack is held back until step 0 is applied (backpressure: memory never falls
    more than one apply behind), take() itself does not wait, another episode's batch is not held behind
    it, and a read waits for both applies."""
    m, acks, store = await make(tmp_path)
    await m.create("e1", INIT)
    await m.create("e2", INIT)
    mem = m.get("e1").memory
    real, gate = mem.apply, threading.Event()

    def gated(batch: DetectionBatch) -> object:
        assert gate.wait(10.0)
        return real(batch)

    monkeypatch.setattr(mem, "apply", gated)
    assert not (await m.take(b(0))).buffered
    assert not (await m.take(b(1))).buffered  # step 1 follows the logged step 0, not the applied state
    assert (await m.take(b(1))).duplicate
    await m.submit(b(0, "e2"))
    assert [(a.episode_id, a.step, a.duplicate) for a in acks.acks] == [
        ("e1", 0, False),
        ("e1", 1, True),  # a re-sent step is re-acknowledged as a duplicate at once
        ("e2", 0, False),
    ]
    reader = asyncio.create_task(m.read("e1", lambda mm: mm.last_applied))
    await asyncio.sleep(0)
    assert not reader.done()  # the gate is closed: no apply has finished
    gate.set()
    assert await reader == 1
    await m.drain()
    assert acks.acks[-1].step == 1 and not acks.acks[-1].duplicate  # step 1's own ack, once step 0 applied
    await store.close()


async def test_a_query_on_a_small_graph_runs_on_the_event_loop(tmp_path, monkeypatch):
    m, _, store = await make(tmp_path)
    await m.create("e1", INIT)
    await m.submit(b(0))
    mem = m.get("e1").memory
    assert len(mem.graph.objects) <= m.settings.inline_query_objects
    real, threads = mem.query, []

    def recorded(req: QueryRequest) -> QueryResult:
        threads.append(threading.get_ident())
        return real(req)

    monkeypatch.setattr(mem, "query", recorded)
    chain = [{"method": "get_geonode_by_name", "args": ["Lot A Parking"]}]
    assert (await m.query("e1", QueryRequest.model_validate({"chain": chain}))).found
    assert threads == [threading.get_ident()]
    await store.close()
