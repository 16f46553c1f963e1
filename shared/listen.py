"""The listening socket every HTTP server binds itself, so a busy port is one line, not a traceback,
and the one uvicorn configuration every server runs with."""

from __future__ import annotations

import errno
import socket
from typing import TYPE_CHECKING

from shared.errors import ConfigError

if TYPE_CHECKING:
    import uvicorn
    from fastapi import FastAPI

#: How long our servers keep an idle keep-alive connection. It must exceed every client's pool expiry
#: (``shared.clients.base.KEEPALIVE_EXPIRY_S``): at uvicorn's default (5 s, the same as httpx's) a
#: client reuses a connection just as the server closes it and gets a ReadError (seen in a benchmark
#: run: encode/httpx#96, Kludex/uvicorn#824 describe the race).
SERVER_KEEP_ALIVE_S = 75


def bind_socket(host: str, port: int, backlog: int = 2048) -> socket.socket:
    """Bind and listen on ``host:port``; a port in use or a bad address is a :class:`ConfigError`."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    # Accepted sockets inherit this; without it uvicorn's split header/body writes meet Nagle + delayed
    # ACK and every request takes ~44 ms instead of ~0.4 ms (measured on loopback when this was added).
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise ConfigError(f"port {port} on {host} is already in use") from None
        raise ConfigError(f"cannot bind {host}:{port}: {exc.strerror}") from None
    sock.listen(backlog)
    sock.set_inheritable(True)
    return sock


def server_config(app: FastAPI) -> uvicorn.Config:
    """Our logging (no uvicorn log config, no access log), a 5 s graceful stop, long keep-alive."""
    import uvicorn

    return uvicorn.Config(
        app,
        log_config=None,
        lifespan="on",
        access_log=False,
        timeout_graceful_shutdown=5,
        timeout_keep_alive=SERVER_KEEP_ALIVE_S,
    )
