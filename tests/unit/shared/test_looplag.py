"""The loop-lag monitor sees a blocked loop, and every service app exports it in /metrics."""

from __future__ import annotations

import asyncio
import time

import pytest
from fastapi.testclient import TestClient
from prometheus_client import CollectorRegistry

from shared.looplag import HISTOGRAM, MAX_GAUGE, LoopLagMonitor
from shared.service import create_service_app
from shared.settings import ServiceSettings

pytestmark = pytest.mark.anyio


def hold_the_loop(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


async def test_a_blocked_loop_shows_as_lag() -> None:
    registry = CollectorRegistry()
    monitor = LoopLagMonitor(registry, interval_s=0.01)
    async with monitor.running():
        await asyncio.sleep(0)  # the monitor's first sleep is due in 10 ms
        hold_the_loop(0.08)  # so it wakes at least 70 ms late
        while registry.get_sample_value(f"{HISTOGRAM}_count") in (None, 0.0):
            await asyncio.sleep(0.005)
    assert (registry.get_sample_value(MAX_GAUGE) or 0.0) >= 0.07
    assert registry.get_sample_value(f"{HISTOGRAM}_bucket", {"le": "0.05"}) == 0.0


def test_every_service_app_exports_the_lag() -> None:
    app = create_service_app("probe", ServiceSettings.model_construct(), use_bus=False)
    with TestClient(app) as client:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            text = client.get("/metrics").text
            counts = [ln for ln in text.splitlines() if ln.startswith(f"{HISTOGRAM}_count")]
            if counts and float(counts[0].split()[-1]) > 0:
                break
            time.sleep(0.02)
        assert counts and float(counts[0].split()[-1]) > 0, text
        assert MAX_GAUGE in text
