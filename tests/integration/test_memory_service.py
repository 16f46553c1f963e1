"""The memory service as a real process: detections over Zenoh, acks after commit, kill -9 and restart."""

from __future__ import annotations

import asyncio

import httpx
import pytest

from services.memory.toyscene import batch, lawnmower, toy_city
from shared import topics
from shared.bus import Bus, Subscription
from shared.clients.memory import MemoryClient
from shared.schemas import AppliedAck, DetectionBatch
from shared.schemas.memory import MemoryEpisodeInit
from shared.schemas.query import QueryRequest
from tests.support.procs import ServiceProcess

pytestmark = [pytest.mark.integration, pytest.mark.anyio]

SCENE = toy_city(7, lots=2, n_rows=2, per_row=6)
POSES = lawnmower(SCENE, stride=50.0)
LOT_VEHICLES = QueryRequest.model_validate(
    {
        "chain": [
            {"method": "get_geonode_by_name", "args": ["Lot A Parking"]},
            {"method": "get_child_nodes", "kwargs": {"relation_type": "contains"}},
            {"method": "filter_by_class", "args": ["vehicle"]},
        ]
    }
)


def batches(episode: str, n: int) -> list[DetectionBatch]:
    return [batch(episode, k, SCENE.objects, POSES[k]) for k in range(n)]


async def next_ack(sub: Subscription, timeout: float) -> AppliedAck:
    msg = await asyncio.wait_for(sub.__aiter__().__anext__(), timeout)
    return AppliedAck.from_bytes(msg.payload)


async def publish_until_acked(bus: Bus, sub: Subscription, b: DetectionBatch, tries: int = 5) -> AppliedAck:
    """Publish, wait for this step's ack; re-publish if the subscription was not routed yet."""
    for _ in range(tries):
        await bus.put(topics.detections(b.episode_id), b.to_bytes())
        try:
            while True:
                ack = await next_ack(sub, 3.0)
                if ack.step == b.step:
                    return ack
        except TimeoutError:
            continue
    raise AssertionError(f"step {b.step} never acknowledged")


async def snapshot_of(mc: MemoryClient, episode: str) -> tuple[str, str]:
    view = await mc.hsg(episode, polygons=True, embeddings=True)
    layers = await mc.scm_layers(episode)
    return view.model_dump_json(), layers.model_dump_json()


async def test_bus_ingest_then_kill_9_and_restart_keep_every_acknowledged_step(router, bus_settings, tmp_path):
    env = {"GEONAV_MEMORY_SNAPSHOT_EVERY": "3"}
    svc = ServiceProcess("memory", router.endpoint, data_dir=tmp_path, env=env).start()
    bus = await Bus.open(bus_settings, "memory-test")
    try:
        sub = bus.subscribe(topics.applied("ep1"))
        async with MemoryClient(svc.url) as mc:
            assert (await mc.init_episode("ep1", MemoryEpisodeInit(priors=SCENE.priors))).created
            todo = batches("ep1", 8)
            assert (await publish_until_acked(bus, sub, todo[0])).step == 0
            # out of order: 2 waits for 1, then both are acknowledged in step order
            await bus.put(topics.detections("ep1"), todo[2].to_bytes())
            await bus.put(topics.detections("ep1"), todo[1].to_bytes())
            assert [(await next_ack(sub, 5.0)).step for _ in range(2)] == [1, 2]
            for b in todo[3:]:
                ack = await publish_until_acked(bus, sub, b)
                assert not ack.duplicate
            dup = await publish_until_acked(bus, sub, todo[2])
            assert dup.duplicate
            # detections for an episode memory does not know are dropped and counted
            await bus.put(topics.detections("ghost"), batches("ghost", 1)[0].to_bytes())
            await bus.put(topics.detections("ep1"), b"{not json")
            deadline = asyncio.get_running_loop().time() + 5
            while True:
                metrics = httpx.get(f"{svc.url}/metrics").text
                if 'reason="unknown_episode"} 1.0' in metrics and 'reason="invalid"} 1.0' in metrics:
                    break
                assert asyncio.get_running_loop().time() < deadline, metrics[-2000:]
                await asyncio.sleep(0.1)
            before = await snapshot_of(mc, "ep1")
            assert (await mc.summary("ep1")).last_applied_step == 7
        svc.kill()  # SIGKILL: no shutdown hook runs
        svc = ServiceProcess("memory", router.endpoint, data_dir=tmp_path, env=env).start()
        async with MemoryClient(svc.url) as mc:
            assert await snapshot_of(mc, "ep1") == before
            summary = await mc.summary("ep1")
            assert summary.last_applied_step == 7 and summary.next_step == 8
            more = batch("ep1", 8, SCENE.objects, POSES[8])
            assert (await publish_until_acked(bus, sub, more)).step == 8
    finally:
        await bus.close()
        svc.stop()


async def test_http_detections_survive_kill_9(router, tmp_path):
    svc = ServiceProcess("memory", router.endpoint, data_dir=tmp_path).start()
    try:
        async with MemoryClient(svc.url) as mc:
            await mc.init_episode("ep2", MemoryEpisodeInit(priors=SCENE.priors))
            for b in batches("ep2", 4):
                await mc.apply_detections(b)
            before = await snapshot_of(mc, "ep2")
            answer = await mc.query("ep2", LOT_VEHICLES, trace=True)
        svc.kill()
        svc = ServiceProcess("memory", router.endpoint, data_dir=tmp_path).start()
        async with MemoryClient(svc.url) as mc:
            assert await snapshot_of(mc, "ep2") == before
            assert await mc.query("ep2", LOT_VEHICLES, trace=True) == answer and answer.found
            # without ?trace=true the same answer less its trace (what the agent reads)
            compact = await mc.query("ep2", LOT_VEHICLES)
            assert compact == answer.model_copy(update={"trace": [], "trace_text": ""}) and answer.trace_text
    finally:
        svc.stop()
