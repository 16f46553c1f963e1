"""Processes and probes of a `geonav up` stack: PID files, spawning, stopping, health, liveliness.

A process is "ours" only while its command line carries :data:`MARKER`, so a recycled PID is never
signalled. :func:`spawn` gives each process its own login and the stack token from the secrets file
(:mod:`services.cli.stack_secrets`) on top of the stack's public environment.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from services.cli.stack_layout import MARKER, StackLayout
from services.cli.stack_secrets import StackSecrets
from shared.errors import ConfigError

# --- processes ----------------------------------------------------------------------------


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie child of ours counts as gone
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


def is_ours(pid: int) -> bool:
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return False
    return MARKER in cmdline


def read_pid(run_dir: Path, name: str) -> int | None:
    try:
        return int((run_dir / f"{name}.pid").read_text().strip())
    except (OSError, ValueError):
        return None


def running(run_dir: Path) -> dict[str, int]:
    """Processes of this run dir that are alive and ours."""
    out = {}
    for pid_file in sorted(run_dir.glob("*.pid")):
        pid = read_pid(run_dir, pid_file.stem)
        if pid is not None and pid_alive(pid) and is_ours(pid):
            out[pid_file.stem] = pid
    return out


def spawn(layout: StackLayout, name: str, argv: list[str]) -> int:
    """Start ``python -m services.cli <argv>`` as process ``name`` with its login and the stack token."""
    log_path = layout.run_dir / f"{name}.log"
    own = StackSecrets.load(layout.run_dir).env_for(name, layout.run_dir)
    env = {**os.environ, **layout.env, **own, "PYTHONUNBUFFERED": "1"}
    with open(log_path, "ab") as log_file:
        proc = subprocess.Popen(
            [sys.executable, "-m", MARKER, *argv],
            stdout=log_file,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,  # Ctrl-C in the terminal reaches the CLI, which stops us in order
        )
    (layout.run_dir / f"{name}.pid").write_text(str(proc.pid))
    return proc.pid


def stop(run_dir: Path, names: list[str], grace: float) -> list[str]:
    """SIGTERM the named processes, SIGKILL what is left after ``grace``; returns who was stopped."""
    pids = {}
    for name in names:
        pid = read_pid(run_dir, name)
        if pid is not None and pid_alive(pid) and is_ours(pid):
            pids[name] = pid
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and any(pid_alive(p) for p in pids.values()):
        time.sleep(0.05)
    for pid in pids.values():
        if pid_alive(pid):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
    for name in names:
        (run_dir / f"{name}.pid").unlink(missing_ok=True)
    return list(pids)


def log_tail(run_dir: Path, name: str, lines: int = 20) -> str:
    try:
        text = (run_dir / f"{name}.log").read_text(errors="replace")
    except OSError:
        return "(no log)"
    return "\n".join(text.splitlines()[-lines:])


def port_free(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def endpoint_port(endpoint: str) -> tuple[str, int]:
    try:
        _, addr = endpoint.split("/", 1)
        host, port = addr.rsplit(":", 1)
        return host.strip("[]"), int(port)
    except ValueError:
        raise ConfigError(f"bad Zenoh endpoint {endpoint!r} (expected e.g. tcp/127.0.0.1:7447)") from None


# --- health -------------------------------------------------------------------------------


def health(url: str, timeout: float = 1.0) -> tuple[int, dict[str, Any]]:
    import httpx

    try:
        r = httpx.get(f"{url}/health", timeout=timeout)
        try:
            body = r.json()
        except ValueError:
            body = {}
        return r.status_code, body
    except httpx.HTTPError as exc:
        return 0, {"reasons": [type(exc).__name__]}


def wait_tcp(host: str, port: int, deadline: float) -> bool:
    while time.monotonic() < deadline:
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def live_workers(endpoint: str, timeout: float = 1.0, *, run_dir: Path | None = None) -> list[str]:
    """Worker ids whose liveliness tokens the router knows about now (as ``cli`` of ``run_dir``'s stack)."""
    import asyncio

    from shared import topics
    from shared.bus import Bus
    from shared.settings import BusSettings

    login: dict[str, Any] = {}
    if run_dir is not None:
        user, password = StackSecrets.load(run_dir).login("cli")
        login = {"user": user, "password": password}

    async def snapshot() -> list[str]:
        bus = await Bus.open(BusSettings(endpoint=endpoint, **login), "cli")
        try:
            keys = await bus.alive_tokens(topics.liveliness_of("perception-worker"), timeout=timeout)
        finally:
            await bus.close()
        return [topics.parse_liveliness(k)[1] for k in keys]

    return asyncio.run(snapshot())
