"""The frame-transport bench over a real router and real echo processes.

``make bench-quick`` failed here with a bare ``TimeoutError``: the measurement began after a fixed
0.3 s pause, so on a loaded machine the first frame could be put before the routes existed, and any
frame dropped under congestion control DROP hung the report. The bench now waits for an echo, skips
late replies by their tag and counts a lost frame.
"""

from __future__ import annotations

import asyncio

import pytest

from services.bench import transport
from shared.bus import Bus

pytestmark = [pytest.mark.integration, pytest.mark.anyio]


def test_a_short_run_measures_every_round_trip_on_both_paths():
    result = transport.run(3)
    assert result["zenoh_round_trip"]["n"] == 3 and result["http_round_trip"]["n"] == 3
    assert result["zenoh_lost"] == 0 and result["payload_bytes"] == transport.FRAME_BYTES
    dispatch = result["dispatch"]  # through the real dispatcher and a real worker, both paths
    assert dispatch["inline"]["n"] + dispatch["inline"]["lost"] == 3
    assert dispatch["by_reference"]["n"] + dispatch["by_reference"]["lost"] == 3
    assert dispatch["frames_by_reference"] >= 3
    assert 0 < dispatch["job_bytes_per_frame"] < transport.FRAME_BYTES  # half the jobs carried no frame
    parts = dispatch["inline"]["breakdown_mean_ms"]
    assert set(parts) == {"transport", "inbound", "dispatcher", "job_round_trip", "worker"}
    if dispatch["inline"]["n"]:  # a frame put with DROP may be lost on a loaded machine
        assert parts["worker"] > 0 and parts["job_round_trip"] > 0  # the dispatcher's histograms were read


async def test_a_late_reply_is_not_taken_for_the_frame_measured(bus_settings):
    echo = await Bus.open(bus_settings, "echo")
    bench = await Bus.open(bus_settings, "bench")
    try:
        pings = echo.subscribe(transport.PING, maxsize=16)
        replies = transport._Replies(bench.subscribe(transport.PONG, maxsize=16).__aiter__())

        async def answer() -> None:
            async for msg in pings:
                await echo.put(transport.PONG, msg.payload, attachment=msg.attachment)

        task = asyncio.create_task(answer())
        await transport._until_echoed(bench, replies)
        await bench.put(transport.PING, b"late", attachment=b"late")  # its reply arrives first
        took = await transport._round_trip(bench, replies, 7, b"frame")
        assert took is not None and took < transport.LOST_AFTER_S
        task.cancel()
        await replies.close()
    finally:
        await bench.close()
        await echo.close()


async def test_a_frame_nobody_answers_is_counted_lost(bus_settings, monkeypatch):
    monkeypatch.setattr(transport, "LOST_AFTER_S", 0.3)
    bench = await Bus.open(bus_settings, "bench")
    try:
        replies = transport._Replies(bench.subscribe(transport.PONG, maxsize=16).__aiter__())
        assert await transport._round_trip(bench, replies, 0, b"frame") is None
        assert await transport._round_trip(bench, replies, 1, b"frame") is None  # and the next read works
        await replies.close()
    finally:
        await bench.close()
