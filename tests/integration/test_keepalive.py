"""Our servers keep an idle keep-alive connection past uvicorn's 5 s default (and every client's
pool expiry), so a pooled connection is never closed just as a client reuses it."""

from __future__ import annotations

import socket
import time

import pytest

from shared.clients.base import KEEPALIVE_EXPIRY_S
from shared.listen import SERVER_KEEP_ALIVE_S
from tests.support.procs import ServiceProcess

pytestmark = [pytest.mark.integration]

REQUEST = b"GET /live HTTP/1.1\r\nHost: test\r\nConnection: keep-alive\r\n\r\n"


def exchange(sock: socket.socket) -> bytes:
    sock.sendall(REQUEST)
    data = b""
    while b"\r\n\r\n" not in data or not data.rstrip().endswith(b"}"):
        chunk = sock.recv(4096)
        if not chunk:
            return data
        data += chunk
    return data


def test_an_idle_connection_outlives_the_uvicorn_default(router, tmp_path):
    assert SERVER_KEEP_ALIVE_S > KEEPALIVE_EXPIRY_S
    proc = ServiceProcess(
        "reasoner", router.endpoint, data_dir=tmp_path, env={"GEONAV_REASONER_SEMANTIC_CLASSES": "false"}
    )
    proc.start(timeout=60)
    try:
        with socket.create_connection(("127.0.0.1", proc.port), timeout=10) as sock:
            assert exchange(sock).startswith(b"HTTP/1.1 200")
            time.sleep(6.0)  # past uvicorn's default timeout_keep_alive of 5 s
            assert exchange(sock).startswith(b"HTTP/1.1 200"), "the server closed an idle connection"
    finally:
        proc.stop()
