"""Frame transport: a 512×512 RGB frame over Zenoh (through the router) vs over HTTP, same payload,
and the frame's way through the dispatcher to a worker, inline vs by reference
(:mod:`services.bench.dispatch_path`).

Both sides are separate processes: an echo process answers each message with the same bytes, and
this process measures the round trip (median, p99) from asyncio — as the services use them.

Zenoh drops a put that matches no subscriber its session knows of, and a frame put with
congestion control DROP (as the simulator puts them) may be dropped on a loaded machine. So the
measurement starts only once a small ping has come back (both subscriptions routed, however long
that takes under load: a fixed pause was not enough), every frame carries its sequence number, and
a frame that does not come back within :data:`LOST_AFTER_S` is counted as lost in the result
instead of failing the whole report.

    python -m services.bench.transport [--n 300]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import time
from collections.abc import AsyncIterator
from typing import Any

import httpx
from fastapi import FastAPI, Request, Response

from services.bench import dispatch_path
from services.bench.procs import free_port, start_router, wait_tcp
from services.bench.stats import summary_ms
from shared.bus import Bus, BusMessage
from shared.errors import BusError, BusTimeout
from shared.settings import BusSettings

FRAME_BYTES = 512 * 512 * 3
PING, PONG = "geonav/bench/ping", "geonav/bench/pong"
WARMUP = 20
#: A round trip of a few milliseconds that has not come back after this long was dropped.
LOST_AFTER_S = 5.0
#: How long the echo may take to become reachable (a router and two sessions on a loaded machine).
READY_WITHIN_S = 60.0
HELLO = b"hello"


async def _zenoh_echo(endpoint: str) -> None:
    bus = await Bus.open(BusSettings(endpoint=endpoint), "echo")
    sub = bus.subscribe(PING, maxsize=16)
    print("ready", flush=True)
    async for msg in sub:
        await bus.put(PONG, msg.payload, attachment=msg.attachment, drop=True)


echo_app = FastAPI()


@echo_app.post("/echo")
async def echo(request: Request) -> Response:
    return Response(await request.body(), media_type="application/octet-stream")


def _http_echo(port: int) -> None:
    import uvicorn

    uvicorn.run(echo_app, host="127.0.0.1", port=port, log_level="warning")


class _Replies:
    """The echo's replies, read with a timeout that loses nothing.

    Why a queue: ``asyncio.wait_for(anext(subscription), t)`` cancels the async generator's pending
    step when it times out, which finalises the generator, and every later read then raises
    StopAsyncIteration (the speed report died so on a loaded machine when the first hello took
    longer than 0.2 s). A pump task moves replies into a queue; ``queue.get`` is safe to cancel."""

    def __init__(self, replies: AsyncIterator[BusMessage]) -> None:
        self._queue: asyncio.Queue[BusMessage] = asyncio.Queue()
        self._pump = asyncio.create_task(self._run(replies), name="bench-echo-replies")

    async def _run(self, replies: AsyncIterator[BusMessage]) -> None:
        async for msg in replies:
            self._queue.put_nowait(msg)

    async def next(self, timeout: float) -> BusMessage:
        return await asyncio.wait_for(self._queue.get(), timeout)

    async def close(self) -> None:
        self._pump.cancel()
        await asyncio.gather(self._pump, return_exceptions=True)


async def _until_echoed(bus: Bus, replies: _Replies) -> None:
    """Ping with a small payload until one comes back: then the echo's subscription is routed to us
    and ours to the echo's session. A hello answered late is skipped by its tag afterwards."""
    deadline = time.monotonic() + READY_WITHIN_S
    while True:
        await bus.put(PING, HELLO, attachment=HELLO)
        try:
            await replies.next(0.2)
            return
        except TimeoutError:
            if time.monotonic() > deadline:
                raise BusTimeout(f"no Zenoh echo within {READY_WITHIN_S:.0f} s of its start") from None


async def _round_trip(bus: Bus, replies: _Replies, seq: int, payload: bytes) -> float | None:
    """Seconds for frame ``seq`` to come back; None when it was dropped (not back in time)."""
    tag = seq.to_bytes(4, "big")
    t = time.perf_counter()
    await bus.put(PING, payload, attachment=tag, drop=True)
    deadline = t + LOST_AFTER_S
    while (left := deadline - time.perf_counter()) > 0:
        try:
            msg = await replies.next(left)
        except TimeoutError:
            return None
        if msg.attachment == tag:
            return time.perf_counter() - t
    return None


async def _measure_zenoh(endpoint: str, n: int, payload: bytes) -> tuple[list[float], int]:
    """Round-trip times of the ``n`` frames after the warm-up, and how many of them were lost."""
    bus = await Bus.open(BusSettings(endpoint=endpoint), "bench")
    try:
        replies = _Replies(bus.subscribe(PONG, maxsize=16).__aiter__())
        try:
            await _until_echoed(bus, replies)
            times, lost = [], 0
            for i in range(n + WARMUP):
                took = await _round_trip(bus, replies, i, payload)
                if i < WARMUP:
                    continue
                if took is None:
                    lost += 1
                else:
                    times.append(took)
            return times, lost
        finally:
            await replies.close()
    finally:
        await bus.close()


async def _measure_http(port: int, n: int, payload: bytes) -> list[float]:
    async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as client:
        times = []
        for i in range(n + WARMUP):
            t = time.perf_counter()
            r = await client.post("/echo", content=payload)
            assert len(r.content) == len(payload)
            if i >= WARMUP:
                times.append(time.perf_counter() - t)
        return times


#: Frames per path through the dispatcher at most (each costs a detection, ~30 ms of a core).
DISPATCH_MAX_N = 100


def run(n: int = 300) -> dict[str, Any]:
    payload = bytes(range(256)) * (FRAME_BYTES // 256)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = start_router(endpoint)
    port = free_port()
    zecho = subprocess.Popen(
        [sys.executable, "-m", "services.bench.transport", "--echo-zenoh", endpoint], stdout=subprocess.PIPE
    )
    hecho = subprocess.Popen([sys.executable, "-m", "services.bench.transport", "--echo-http", str(port)])
    try:
        assert zecho.stdout is not None
        zecho.stdout.readline()
        wait_tcp(port)
        z, lost = asyncio.run(_measure_zenoh(endpoint, n, payload))
        h = asyncio.run(_measure_http(port, n, payload))
        dispatch = dispatch_path.run(endpoint, min(n, DISPATCH_MAX_N))
    finally:
        for p in (zecho, hecho):
            p.terminate()
            p.wait(5)
        router.terminate()
        router.wait(5)
    if not z:
        raise BusError(f"every one of {n} frames over Zenoh was lost")
    zs, hs = summary_ms(z), summary_ms(h)
    return {
        "payload_bytes": len(payload),
        "zenoh_round_trip": zs,
        "zenoh_lost": lost,
        "http_round_trip": hs,
        "ratio_zenoh_over_http_median": round(zs["median_ms"] / hs["median_ms"], 3),
        "dispatch": dispatch,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--n", type=int, default=300)
    p.add_argument("--echo-zenoh")
    p.add_argument("--echo-http", type=int)
    args = p.parse_args()
    if args.echo_zenoh:
        asyncio.run(_zenoh_echo(args.echo_zenoh))
    elif args.echo_http:
        _http_echo(args.echo_http)
    else:
        print(json.dumps(run(args.n), indent=2))


if __name__ == "__main__":
    main()
