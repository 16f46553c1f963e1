"""``/events`` history replay against a real orchestrator process: a client that leaves mid-replay
costs one request, not one warning per event written into its dead socket.

The orchestrator's store is filled before it starts with one finished episode of many events, so
the whole stream is a replay (no runner, no other service needed).
"""

from __future__ import annotations

import socket
import struct
import time
from pathlib import Path

import httpx
import pytest

from services.orchestrator.storage.base import Event
from services.orchestrator.storage.sqlite import SqliteEpisodeStore
from shared.schemas import EpisodeRequest, EpisodeState
from tests.support.procs import RouterProcess, ServiceProcess

pytestmark = [pytest.mark.integration]

EVENTS = 400
EPISODE = "ep-replay0001"
ROUTE = "/v1/episodes/{episode_id}/events"


def finished_episode(data_dir: Path) -> None:
    store = SqliteEpisodeStore(data_dir / "orchestrator.sqlite")
    try:
        store.insert(EPISODE, EpisodeRequest(dataset_episode="synthetic_block_0:3:0"), idem_key=None)
        pad = "x" * 300  # events of a realistic size: a decision carries its reasoning
        store.append_events(EPISODE, [Event(i, "step", {"step": i, "pad": pad}) for i in range(EVENTS)])
        store.finish(EPISODE, EpisodeState.FINISHED)
    finally:
        store.close()


def leave_after_first_event(port: int) -> None:
    """Read the start of the stream, then reset the connection (a closed tab, a killed client)."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as c:
        c.sendall(f"GET /v1/episodes/{EPISODE}/events HTTP/1.1\r\nHost: test\r\n\r\n".encode())
        got = b""
        while b"\n\n" not in got.partition(b"\r\n\r\n")[2]:
            chunk = c.recv(4096)
            assert chunk, "the stream ended before its first event"
            got += chunk
        c.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))


def streams_served(url: str) -> float:
    text = httpx.get(f"{url}/metrics", timeout=5).text
    return sum(
        float(line.rsplit(" ", 1)[1])
        for line in text.splitlines()
        if line.startswith("http_requests_total{") and f'route="{ROUTE}"' in line
    )


def test_a_client_gone_mid_replay_stops_the_replay_quietly(router: RouterProcess, tmp_path: Path) -> None:
    finished_episode(tmp_path)
    svc = ServiceProcess("orchestrator", router.endpoint, data_dir=tmp_path).start()
    try:
        full = httpx.get(f"{svc.url}/v1/episodes/{EPISODE}/events", timeout=30).text
        assert full.count("event: step\n") == EVENTS and full.rstrip().endswith('"status":"finished"}')
        for _ in range(3):
            leave_after_first_event(svc.port)
        # The middleware counts a request once its handler has returned: all four have ended here.
        deadline = time.monotonic() + 30
        while streams_served(svc.url) < 4:
            assert time.monotonic() < deadline, "a replay to a departed client never ended"
            time.sleep(0.05)
        assert "socket.send() raised exception" not in svc.output()
        assert [line for line in svc.output().splitlines() if " WARNING " in line or " ERROR " in line] == []
    finally:
        svc.stop()
