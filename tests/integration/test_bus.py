"""The asyncio Zenoh bridge over a real router process."""

from __future__ import annotations

import asyncio
import statistics
import time

import numpy as np
import pytest

from shared import topics
from shared.bus import Answer, Bus, IncomingQuery, Overflow
from shared.errors import BusError
from shared.schemas import AppliedAck
from shared.settings import BusSettings
from tests.support.procs import Proc, free_port
from tests.support.routes import until_answered, until_subscribed

pytestmark = [pytest.mark.integration, pytest.mark.anyio]


async def test_pubsub_of_a_512px_rgb_frame(bus_settings):
    a = await Bus.open(bus_settings, "a")
    b = await Bus.open(bus_settings, "b")
    try:
        sub = b.subscribe(topics.observation("e1"), maxsize=64)
        await until_subscribed(a, topics.observation("e1"), sub, probe=b"probe")
        frame = np.random.default_rng(1).integers(0, 255, (512, 512, 3), dtype=np.uint8).tobytes()
        await a.put(topics.observation("e1"), frame, attachment=b'{"step":1}')
        it = sub.__aiter__()
        while (msg := await asyncio.wait_for(it.__anext__(), 5)).payload == b"probe":
            pass
        assert msg.payload == frame and msg.attachment == b'{"step":1}'
        assert msg.key == topics.observation("e1")
    finally:
        await a.close()
        await b.close()


async def test_async_query_reply(bus_settings):
    server = await Bus.open(bus_settings, "server")
    client = await Bus.open(bus_settings, "client")

    async def handler(q: IncomingQuery) -> Answer:
        await asyncio.sleep(0.01)
        return Answer(q.payload[::-1], attachment=b"meta")

    try:
        server.declare_queryable(topics.worker_job("w1"), handler)
        await until_answered(client, topics.worker_job("w1"))
        replies = await asyncio.gather(
            *(client.get(topics.worker_job("w1"), payload=f"job{i}".encode()) for i in range(20))
        )
        assert [r[0].payload for r in replies] == [f"job{i}".encode()[::-1] for i in range(20)]
        assert all(r[0].ok and r[0].attachment == b"meta" for r in replies)
        assert await client.get(topics.worker_job("nobody"), timeout=0.5) == []
    finally:
        await server.close()
        await client.close()


async def test_queryable_errors_become_error_replies(bus_settings):
    from shared.errors import InvalidInput

    server = await Bus.open(bus_settings, "server")
    client = await Bus.open(bus_settings, "client")

    async def handler(q: IncomingQuery) -> Answer:
        raise InvalidInput("bad frame")

    try:
        server.declare_queryable(topics.worker_job("w2"), handler)
        await until_answered(client, topics.worker_job("w2"))
        (reply,) = await client.get(topics.worker_job("w2"), payload=b"x")
        assert not reply.ok and b"bad frame" in reply.payload
    finally:
        await server.close()
        await client.close()


async def test_invalid_payloads_are_dropped_not_fatal(bus_settings):
    a = await Bus.open(bus_settings, "a")
    b = await Bus.open(bus_settings, "b")
    try:
        sub = b.subscribe(topics.applied_all())
        await asyncio.sleep(0.2)
        await a.put(topics.applied("e"), b"{not json")
        await a.put(topics.applied("e"), AppliedAck(episode_id="e", step=3).to_bytes())
        it = sub.models(AppliedAck).__aiter__()
        _, ack = await asyncio.wait_for(it.__anext__(), 5)
        assert ack.step == 3 and sub.invalid == 1
    finally:
        await a.close()
        await b.close()


async def test_bounded_queue_drops_oldest(bus_settings):
    a = await Bus.open(bus_settings, "a")
    b = await Bus.open(bus_settings, "b")
    try:
        sub = b.subscribe("geonav/test/stream", maxsize=2, overflow=Overflow.DROP_OLDEST)
        # no fixed sleeps: probe until the subscription is live, count what arrives (a loaded CI box
        # may take longer than any chosen pause)
        while sub.received == 0:
            await a.put("geonav/test/stream", b"probe")
            await asyncio.sleep(0.05)
        await asyncio.sleep(0.2)  # probes still in flight land before the stream starts
        received, dropped = sub.received, sub.dropped
        queued = received - dropped  # nothing has been read yet
        for i in range(10):
            await a.put("geonav/test/stream", str(i).encode())
        deadline = time.monotonic() + 10
        while sub.received < received + 10 and time.monotonic() < deadline:
            await asyncio.sleep(0.02)
        assert sub.received == received + 10, "the stream did not arrive"
        it = sub.__aiter__()
        got = [(await it.__anext__()).payload for _ in range(2)]
        assert got == [b"8", b"9"] and sub.dropped - dropped == 8 + queued
    finally:
        await a.close()
        await b.close()


async def test_killed_worker_is_reported_gone_within_one_second(router, bus_settings):
    watcher = await Bus.open(bus_settings, "watcher")
    worker = Proc(["serve", "perception-worker", "--id", "wk", "--zenoh", router.endpoint]).start()
    try:
        watch = watcher.watch_liveliness(topics.liveliness_of("perception-worker"))
        events = watch.__aiter__()
        ev = await asyncio.wait_for(events.__anext__(), 30)
        assert ev.alive and ev.key.endswith("/wk")
        t0 = time.monotonic()
        worker.kill()
        ev = await asyncio.wait_for(events.__anext__(), 5)
        assert not ev.alive and time.monotonic() - t0 < 1.0
    finally:
        worker.stop()
        await watcher.close()


async def test_unreachable_router_is_a_bus_error():
    with pytest.raises(BusError, match="cannot reach the Zenoh router"):
        await Bus.open(BusSettings(endpoint=f"tcp/127.0.0.1:{free_port()}"), "x")


async def test_round_trip_of_a_frame_through_the_router(bus_settings):
    """Sanity bound only; the measured figure goes to docs/benchmarks.md via `geonav bench`."""
    a = await Bus.open(bus_settings, "a")
    b = await Bus.open(bus_settings, "b")
    try:
        echo = b.subscribe("geonav/test/ping", maxsize=4)
        back = a.subscribe("geonav/test/pong", maxsize=4)

        async def pump():
            async for m in echo:
                await b.put("geonav/test/pong", m.payload)

        task = asyncio.create_task(pump())
        await until_subscribed(a, "geonav/test/ping", back, probe=b"probe")  # both ways routed
        await asyncio.sleep(0.2)  # not for a route: the last probes' echoes land, then are read
        it = back.__aiter__()
        for _ in range(back.received - back.dropped):
            await it.__anext__()
        frame = bytes(512 * 512 * 3)
        times = []
        for _ in range(30):
            t = time.perf_counter()
            await a.put("geonav/test/ping", frame)
            await asyncio.wait_for(it.__anext__(), 5)
            times.append(time.perf_counter() - t)
        task.cancel()
        assert statistics.median(times) < 0.5
    finally:
        await a.close()
        await b.close()
