"""Listening socket for the worker's optional HTTP port: a busy port is one line, not a traceback."""

from __future__ import annotations

import errno
import socket

from shared.errors import ConfigError


def bind_socket(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise ConfigError(f"port {port} on {host} is already in use") from None
        raise ConfigError(f"cannot bind {host}:{port}: {exc.strerror}") from None
    sock.listen(256)
    sock.set_inheritable(True)
    return sock
