"""The supervisor of a `geonav up` stack: restart what dies, with back-off, and count it.

A small loop over the PID files rather than supervisord or circus: the run directory already holds
every process's PID file, argv (:func:`stack_layout.argv_of`) and login (:mod:`stack_secrets`), and
``geonav down`` / ``scale`` / the fault tests already work on those files. A supervisor library would
keep a second copy of that state (its own config, its own process table) that both must agree on,
and it would have to run each process itself, so ``spawn``'s credentials and PID files would move
into its config. The loop is about a hundred lines and has no dependency.

``geonav up`` starts it as the process ``supervisor`` of the run directory. Every ``POLL_S`` it
re-reads ``stack.json`` (so ``geonav scale`` changes what it watches), reaps its children, and
restarts each expected process that is not alive: at once the first time, then after a delay that
doubles per consecutive death (``BACKOFF_MIN_S`` … ``BACKOFF_MAX_S``), reset once a process stayed up
``STABLE_S``. Restarts are written to ``restarts.json`` for ``geonav status``. ``geonav down`` stops
the supervisor before anything else, so nothing it stops is brought back.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from threading import Event

from services.cli.stack_layout import StackLayout, all_names, argv_of
from services.cli.stack_procs import is_ours, pid_alive, read_pid, spawn

NAME = "supervisor"
RESTARTS_FILE = "restarts.json"
POLL_S = 0.2
BACKOFF_MIN_S = 0.5
BACKOFF_MAX_S = 30.0
STABLE_S = 30.0


@dataclass
class Watch:
    """What the supervisor knows of one process."""

    restarts: int = 0
    consecutive: int = 0  # deaths since it last stayed up STABLE_S
    started_at: float = 0.0  # monotonic time of the last (re)start
    retry_at: float = 0.0  # monotonic time before which it is not restarted again
    down: bool = False  # its death was noticed and it was not restarted yet

    def delay(self) -> float:
        if self.consecutive <= 1:
            return 0.0
        return float(min(BACKOFF_MAX_S, BACKOFF_MIN_S * 2 ** (self.consecutive - 2)))


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("supervise", help="(started by `geonav up`) restart the stack's processes that die")
    p.add_argument("--run-dir", type=Path, default=Path(".geonav/run"), help="PID/log directory")
    p.set_defaults(handler=_supervise)


def read_restarts(run_dir: Path) -> dict[str, int]:
    """Processes the supervisor restarted, with how often (empty when unsupervised or none died)."""
    try:
        data = json.loads((run_dir / RESTARTS_FILE).read_text())
        return {str(k): int(v["restarts"]) for k, v in data.items() if int(v["restarts"])}
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return {}


def _alive(run_dir: Path, name: str) -> bool:
    pid = read_pid(run_dir, name)
    return pid is not None and pid_alive(pid) and is_ours(pid)


def _reap() -> None:
    """Collect the exit status of our children, so a dead one does not linger as a zombie."""
    with contextlib.suppress(ChildProcessError):
        while os.waitpid(-1, os.WNOHANG)[0] != 0:
            pass


def _save(run_dir: Path, watches: dict[str, Watch]) -> None:
    tmp = run_dir / f".{RESTARTS_FILE}.tmp"
    tmp.write_text(json.dumps({n: asdict(w) for n, w in watches.items()}, indent=2))
    tmp.replace(run_dir / RESTARTS_FILE)


def supervise(run_dir: Path, stop: Event) -> None:
    """Keep every process of ``run_dir``'s stack alive until ``stop`` is set or the stack is gone."""
    watches: dict[str, Watch] = {}
    while not stop.wait(POLL_S):
        _reap()
        layout = StackLayout.load(run_dir)
        if layout is None:  # `geonav down` removed stack.json: nothing left to keep alive
            return
        now = time.monotonic()
        for name in reversed(all_names(layout)):  # router first, workers last
            w = watches.setdefault(name, Watch(started_at=now))
            if _alive(run_dir, name):
                if w.consecutive and now - w.started_at > STABLE_S:
                    w.consecutive = 0  # it stayed up: the next death is restarted at once again
                continue
            if not w.down:  # a death just noticed
                w.down = True
                w.consecutive += 1
                w.retry_at = now + w.delay()
            if now < w.retry_at:
                continue  # died again soon after a restart: wait out the back-off first
            spawn(layout, name, argv_of(layout, name))
            w.down = False
            w.restarts += 1
            w.started_at = now
            _save(run_dir, watches)


def _supervise(args: argparse.Namespace) -> int:
    stop = Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    supervise(args.run_dir, stop)
    return 0
