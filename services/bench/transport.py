"""Frame transport: a 512×512 RGB frame over Zenoh (through the router) vs over HTTP, same payload.

Both sides are separate processes: an echo process answers each message with the same bytes, and
this process measures the round trip (median, p99) from asyncio — as the services use them.

    python -m services.bench.transport [--n 300]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import time
from typing import Any

import httpx
from fastapi import FastAPI, Request, Response

from services.bench.procs import free_port, start_router, wait_tcp
from services.bench.stats import summary_ms

FRAME_BYTES = 512 * 512 * 3
PING, PONG = "geonav/bench/ping", "geonav/bench/pong"


async def _zenoh_echo(endpoint: str) -> None:
    from shared.bus import Bus
    from shared.settings import BusSettings

    bus = await Bus.open(BusSettings(endpoint=endpoint), "echo")
    sub = bus.subscribe(PING, maxsize=16)
    print("ready", flush=True)
    async for msg in sub:
        await bus.put(PONG, msg.payload, drop=True)


echo_app = FastAPI()


@echo_app.post("/echo")
async def echo(request: Request) -> Response:
    return Response(await request.body(), media_type="application/octet-stream")


def _http_echo(port: int) -> None:
    import uvicorn

    uvicorn.run(echo_app, host="127.0.0.1", port=port, log_level="warning")


async def _measure_zenoh(endpoint: str, n: int, payload: bytes) -> list[float]:
    from shared.bus import Bus
    from shared.settings import BusSettings

    bus = await Bus.open(BusSettings(endpoint=endpoint), "bench")
    try:
        it = bus.subscribe(PONG, maxsize=16).__aiter__()
        await asyncio.sleep(0.3)
        times = []
        for i in range(n + 20):
            t = time.perf_counter()
            await bus.put(PING, payload, drop=True)
            await asyncio.wait_for(it.__anext__(), 10)
            if i >= 20:
                times.append(time.perf_counter() - t)
        return times
    finally:
        await bus.close()


async def _measure_http(port: int, n: int, payload: bytes) -> list[float]:
    async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as client:
        times = []
        for i in range(n + 20):
            t = time.perf_counter()
            r = await client.post("/echo", content=payload)
            assert len(r.content) == len(payload)
            if i >= 20:
                times.append(time.perf_counter() - t)
        return times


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
        z = asyncio.run(_measure_zenoh(endpoint, n, payload))
        h = asyncio.run(_measure_http(port, n, payload))
    finally:
        for p in (zecho, hecho):
            p.terminate()
            p.wait(5)
        router.terminate()
        router.wait(5)
    zs, hs = summary_ms(z), summary_ms(h)
    return {
        "payload_bytes": len(payload),
        "zenoh_round_trip": zs,
        "http_round_trip": hs,
        "ratio_zenoh_over_http_median": round(zs["median_ms"] / hs["median_ms"], 3),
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
