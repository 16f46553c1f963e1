"""Test-wide fixtures: offline models, free ports, a real Zenoh router process."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

import pytest

from tests.support.procs import RouterProcess, free_port


@pytest.fixture
def anyio_backend() -> str:
    return "asyncio"


@pytest.fixture
def router():
    """A real router process (``geonav serve router``) on a free loopback port."""
    proc = RouterProcess(f"tcp/127.0.0.1:{free_port()}")
    proc.start()
    yield proc
    proc.stop()


@pytest.fixture
def bus_settings(router):
    from shared.settings import BusSettings

    return BusSettings(endpoint=router.endpoint, lease_ms=1000)
