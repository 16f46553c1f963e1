"""A whole stack (router, five services, perception workers) for one benchmark, on free ports.

The reports never take the default ports (8101–8105, 7447): a stack a user keeps up with
``geonav up`` stays untouched. The stack is the one ``geonav up`` starts
(:mod:`services.cli.stack`), so the numbers are a deployment's numbers.
"""

from __future__ import annotations

import argparse
import contextlib
import random
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from services.cli.stack import HTTP_ORDER, StackLayout, port_free, read_pid, start_stack, stop_stack
from shared.errors import ConfigError


@dataclass(frozen=True)
class StackOptions:
    run_dir: Path
    data_dir: Path
    workers: int = 2
    parallel: int = 8
    base_port: int = 0  # 0: a free block of ports
    endpoint: str = ""  # "": a free router port
    timeout: float = 300.0
    env: tuple[str, ...] = ()
    extra_env: dict[str, str] = field(default_factory=dict)
    keep_data: bool = False  # the services' SQLite stores (~70 KB per step); logs stay in run_dir either way


def free_block(n: int, host: str = "127.0.0.1", tries: int = 200) -> int:
    """The first of ``n`` consecutive free TCP ports (random start, so parallel runs rarely collide)."""
    rng = random.Random()
    for _ in range(tries):
        base = rng.randrange(20_000, 60_000 - n)
        if all(port_free(host, base + i) for i in range(n)):
            return base
    raise ConfigError(f"no block of {n} free ports found")


def layout_for(world: Path, opts: StackOptions) -> StackLayout:
    from services.bench.navbench import stack_for

    base = opts.base_port or free_block(len(HTTP_ORDER) + 1)
    endpoint = opts.endpoint or f"tcp/127.0.0.1:{base + len(HTTP_ORDER)}"
    ns = argparse.Namespace(
        run_dir=opts.run_dir,
        perception_workers=opts.workers,
        endpoint=endpoint,
        base_port=base,
        data_dir=opts.data_dir,
        env=list(opts.env),
        parallel=opts.parallel,
    )
    return stack_for(world, ns, extra_env=opts.extra_env)  # type: ignore[no-any-return]


@contextlib.contextmanager
def running(world: Path, opts: StackOptions) -> Iterator[StackLayout]:
    layout = layout_for(world, opts)
    start_stack(layout, timeout=opts.timeout, out=sys.stderr)
    try:
        yield layout
    finally:
        stop_stack(layout.run_dir)
        if not opts.keep_data:
            shutil.rmtree(layout.data_dir, ignore_errors=True)


def scale_workers(layout: StackLayout, count: int, timeout: float = 60.0) -> None:
    """``geonav scale perception-worker N`` on the running stack (the CLI a user would run)."""
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.cli",
            "scale",
            "perception-worker",
            str(count),
            "--run-dir",
            str(layout.run_dir),
            "--timeout",
            str(timeout),
        ],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise ConfigError(f"scaling to {count} perception workers failed: {r.stderr.strip()[-300:]}")
    loaded = StackLayout.load(layout.run_dir)
    if loaded is not None:
        layout.workers = loaded.workers
    time.sleep(1.0)  # the dispatcher sees the new tokens through liveliness


def pids(layout: StackLayout) -> dict[str, int]:
    """Every process of the stack by name (router, services, ``worker-<id>``)."""
    names = ["router", *HTTP_ORDER, *(f"worker-{w}" for w in layout.workers)]
    out = {}
    for name in names:
        pid = read_pid(layout.run_dir, name)
        if pid is not None:
            out[name] = pid
    return out


def service_of(name: str) -> str:
    """Group worker processes under one name for per-service figures."""
    return "perception workers" if name.startswith("worker-") else name


def describe(layout: StackLayout) -> dict[str, Any]:
    return {
        "endpoint": layout.endpoint,
        "ports": dict(layout.ports),
        "workers": len(layout.workers),
        "parallel": int(layout.env.get("GEONAV_ORCHESTRATOR_PARALLEL_EPISODES", "0") or 0),
    }
