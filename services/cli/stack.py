"""``geonav up`` / ``down`` / ``status`` / ``scale``: the stack as separate processes, authenticated.

State lives in the run directory (default ``.geonav/run``): one ``<name>.pid`` and ``<name>.log`` per
process, ``stack.json`` with the ports and endpoint (no secret), and ``secrets/`` (0700, files 0600)
with this stack's Zenoh logins, the router's access-control list and the stack token
(:mod:`services.cli.stack_secrets`). ``up`` generates those first, so the bus and the internal HTTP
APIs are closed to anyone outside the stack from the first process on; then it waits until every
``/health`` is 200; on failure it names the service, prints the tail of its log, stops what it
started and exits 1. ``down`` sends SIGTERM, then SIGKILL after a grace period, and only to
processes whose command line is one of ours (a recycled PID is left alone), then removes the secrets.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from services.cli import deploy_secrets, supervise
from services.cli.stack_layout import (
    HTTP_ORDER,
    MARKER,
    MAX_WORKERS,
    StackError,
    StackLayout,
    all_names,
    argv_of,
    build_layout,
)
from services.cli.stack_procs import (
    endpoint_port,
    health,
    is_ours,
    live_workers,
    log_tail,
    pid_alive,
    port_free,
    read_pid,
    running,
    spawn,
    stop,
    wait_tcp,
)
from services.cli.stack_secrets import StackSecrets
from shared.errors import ConfigError, GeoNavError
from shared.settings import DEFAULT_ROUTER_ENDPOINT

__all__ = [
    "HTTP_ORDER",
    "MARKER",
    "StackError",
    "StackLayout",
    "build_layout",
    "health",
    "is_ours",
    "live_workers",
    "pid_alive",
    "port_free",
    "read_pid",
    "register",
    "spawn",
    "stack_status",
    "start_stack",
    "stop_stack",
    "wait_tcp",
]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--run-dir", type=Path, default=Path(".geonav/run"), help="PID/log directory")

    up = sub.add_parser("up", parents=[common], help="start router, services and perception workers")
    up.add_argument("--perception-workers", type=int, default=1, metavar="N", help="number of workers (default 1)")
    up.add_argument("--worker-backend", default="classical", help="detector backend of the workers")
    up.add_argument("--zenoh", dest="endpoint", default=DEFAULT_ROUTER_ENDPOINT, help="router endpoint")
    up.add_argument("--base-port", type=int, default=8101, help="first HTTP port (5 consecutive ports)")
    up.add_argument("--data-dir", type=Path, default=Path(".geonav/data"), help="data directory of the services")
    up.add_argument("--timeout", type=float, default=90.0, help="seconds to wait for every /health (default 90)")
    up.add_argument(
        "--no-supervise", action="store_true", help="do not restart processes that die (no supervisor process)"
    )
    up.add_argument(
        "--env", action="append", default=[], metavar="KEY=VALUE", help="extra environment for every process"
    )
    up.set_defaults(handler=_up)

    down = sub.add_parser("down", parents=[common], help="stop everything `geonav up` started")
    down.add_argument("--grace", type=float, default=8.0, help="seconds between SIGTERM and SIGKILL")
    down.set_defaults(handler=_down)

    st = sub.add_parser("status", parents=[common], help="health of each service and the live workers")
    st.add_argument("--json", action="store_true", help="machine-readable output")
    st.set_defaults(handler=_status)

    sc = sub.add_parser("scale", parents=[common], help="add or remove perception workers on a running stack")
    sc.add_argument("what", choices=["perception-worker"])
    sc.add_argument("count", type=int)
    sc.add_argument("--timeout", type=float, default=30.0)
    sc.set_defaults(handler=_scale)

    supervise.register(sub)
    deploy_secrets.register(sub)


# --- commands -----------------------------------------------------------------------------


def start_stack(layout: StackLayout, *, timeout: float, out: Any = sys.stdout, supervised: bool = False) -> None:
    """Start every process and wait for health; on failure stop what was started and raise.

    ``supervised`` (what ``geonav up`` does) then starts the supervisor (:mod:`services.cli.supervise`);
    the fault tests leave it off, since they kill and restart processes themselves.
    """
    layout.run_dir.mkdir(parents=True, exist_ok=True)
    if running(layout.run_dir):
        raise StackError(f"a stack is already running from {layout.run_dir} (run `geonav down` first)")
    rhost, rport = endpoint_port(layout.endpoint)
    busy = [f"{n} port {p}" for n, p in layout.ports.items() if not port_free(layout.host, p)]
    if not port_free(rhost, rport):
        busy.insert(0, f"router port {rport}")
    if busy:
        raise StackError(f"cannot start: {', '.join(busy)} already in use")
    for log in layout.run_dir.glob("*.log"):
        log.unlink()
    StackSecrets.generate(layout).save(layout.run_dir)  # before any process: none starts unauthenticated
    layout.save()
    started = time.monotonic()
    deadline = started + timeout
    try:
        spawn(layout, "router", argv_of(layout, "router"))
        if not wait_tcp(rhost, rport, deadline):
            _fail(layout, "router", "did not open its listen endpoint")
        for name in HTTP_ORDER:
            spawn(layout, name, argv_of(layout, name))
        for wid in layout.workers:  # workers need only the router; perception is healthy once one is live
            spawn(layout, f"worker-{wid}", argv_of(layout, f"worker-{wid}"))
        _wait_healthy(layout, deadline)
        _wait_workers(layout, set(layout.workers), deadline)
        if supervised:
            spawn(layout, supervise.NAME, ["supervise", "--run-dir", str(layout.run_dir)])
    except BaseException:
        stop(layout.run_dir, all_names(layout), grace=3.0)
        raise
    print(
        f"stack up in {time.monotonic() - started:.1f}s: router {layout.endpoint}, "
        + ", ".join(f"{n} :{layout.ports[n]}" for n in HTTP_ORDER)
        + f", {len(layout.workers)} perception worker(s)",
        file=out,
    )


def _fail(layout: StackLayout, name: str, why: str) -> None:
    raise StackError(
        f"{name} {why}; last lines of {layout.run_dir / (name + '.log')}:\n{log_tail(layout.run_dir, name)}"
    )


def _wait_healthy(layout: StackLayout, deadline: float) -> None:
    """Until every /health is 200; a simulator that reports its world failed to load stops the wait at once."""
    from services.simulator.readiness import load_failure

    pending = set(HTTP_ORDER)
    last: dict[str, str] = {}
    while pending:
        for name in sorted(pending):
            pid = read_pid(layout.run_dir, name)
            if pid is None or not pid_alive(pid):
                _fail(layout, name, "exited during start-up")
            code, body = health(layout.url(name), timeout=0.5)
            if code == 200:
                pending.discard(name)
                continue
            reasons = body.get("reasons", [])
            failure = load_failure(reasons) if name == "simulator" and isinstance(reasons, list) else None
            if failure is not None:
                raise StackError(f"the simulator could not load its world: {failure}")
            last[name] = "; ".join(str(r) for r in reasons) or f"HTTP {code}"
        if pending and time.monotonic() > deadline:
            name = sorted(pending)[0]
            _fail(layout, name, f"not healthy in time ({last.get(name, 'no answer')})")
        if pending:
            time.sleep(0.1)


def _wait_workers(layout: StackLayout, wanted: set[str], deadline: float) -> None:
    while wanted:
        for wid in sorted(wanted):
            pid = read_pid(layout.run_dir, f"worker-{wid}")
            if pid is None or not pid_alive(pid):
                _fail(layout, f"worker-{wid}", "exited during start-up")
        if wanted <= set(live_workers(layout.endpoint, timeout=0.5, run_dir=layout.run_dir)):
            return
        if time.monotonic() > deadline:
            _fail(layout, f"worker-{sorted(wanted)[0]}", "did not declare its liveliness token in time")
        time.sleep(0.1)


def _up(args: argparse.Namespace) -> int:
    start_stack(build_layout(args), timeout=args.timeout, supervised=not args.no_supervise)
    return 0


def stop_stack(run_dir: Path, grace: float = 8.0) -> list[str]:
    layout = StackLayout.load(run_dir)
    names = sorted(p.stem for p in run_dir.glob("*.pid")) if run_dir.exists() else []
    if layout is not None:
        order = all_names(layout)
        names = [n for n in order if n in names] + [n for n in names if n not in order]
    # the supervisor first (it would restart the rest), then workers, router last, so nothing
    # reconnects into a half-stopped stack
    stopped = stop(run_dir, [n for n in names if n == supervise.NAME], grace)
    workers = [n for n in names if n.startswith("worker-")]
    others = [n for n in names if not n.startswith("worker-") and n not in ("router", supervise.NAME)]
    stopped += stop(run_dir, workers, grace) + stop(run_dir, others, grace)
    stopped += stop(run_dir, [n for n in names if n == "router"], grace)
    (run_dir / "stack.json").unlink(missing_ok=True)
    (run_dir / supervise.RESTARTS_FILE).unlink(missing_ok=True)
    StackSecrets.remove(run_dir)
    return stopped


def _down(args: argparse.Namespace) -> int:
    stopped = stop_stack(args.run_dir, args.grace)
    print(f"stopped {len(stopped)} process(es)" + (f": {', '.join(stopped)}" if stopped else " (nothing was running)"))
    return 0


def stack_status(run_dir: Path) -> dict[str, Any]:
    layout = StackLayout.load(run_dir)
    if layout is None:
        return {"running": False, "services": {}, "workers": []}
    alive = running(run_dir)
    restarts = supervise.read_restarts(run_dir)
    services = {}
    for name in HTTP_ORDER:
        code, body = health(layout.url(name))
        services[name] = {
            "url": layout.url(name),
            "pid": alive.get(name),
            "health": "ok" if code == 200 else ("unready" if code == 503 else "down"),
            "reasons": body.get("reasons", []),
            "restarts": restarts.get(name, 0),
        }
    try:
        workers = live_workers(layout.endpoint, run_dir=run_dir)
    except GeoNavError:
        workers = []
    return {
        "running": bool(alive),
        "router": {"endpoint": layout.endpoint, "pid": alive.get("router"), "restarts": restarts.get("router", 0)},
        "services": services,
        "workers": workers,
        "supervisor": {"pid": alive.get(supervise.NAME)},
        "restarts": restarts,  # every process the supervisor restarted, workers included
    }


def _status(args: argparse.Namespace) -> int:
    st = stack_status(args.run_dir)
    if args.json:
        print(json.dumps(st, indent=2))
        return 0 if st["running"] else 1
    if not st["running"]:
        print(f"no stack running from {args.run_dir}")
        return 1
    print(f"router       {st['router']['endpoint']}  pid {st['router']['pid']}  restarts {st['router']['restarts']}")
    for name, s in st["services"].items():
        extra = f"  ({'; '.join(s['reasons'])})" if s["reasons"] else ""
        print(f"{name:<13}{s['health']:<8} {s['url']}  pid {s['pid']}  restarts {s['restarts']}{extra}")
    print(f"perception workers alive: {len(st['workers'])} ({', '.join(st['workers']) or 'none'})")
    worker_restarts = {n: c for n, c in st["restarts"].items() if n.startswith("worker-")}
    if worker_restarts:
        print("worker restarts: " + ", ".join(f"{n.removeprefix('worker-')} {c}" for n, c in worker_restarts.items()))
    sup = st["supervisor"]["pid"]
    print(f"supervisor   pid {sup}" if sup else "supervisor   none (processes that die stay down)")
    return 0


def _live_worker_ids(layout: StackLayout) -> list[str]:
    """The workers whose process is alive; the PID files of the dead ones are dropped (and said so)."""
    alive = running(layout.run_dir)
    dead = [w for w in layout.workers if f"worker-{w}" not in alive]
    if dead:
        stop(layout.run_dir, [f"worker-{w}" for w in dead], grace=0.0)  # only unlinks: nothing is alive
        layout.workers = [w for w in layout.workers if w not in dead]
        layout.save()
        print(f"{len(dead)} worker(s) had exited: {', '.join(dead)}")
    return list(layout.workers)


def _scale(args: argparse.Namespace) -> int:
    layout = StackLayout.load(args.run_dir)
    if layout is None or not running(args.run_dir):
        raise StackError(f"no stack running from {args.run_dir}")
    if not 0 <= args.count <= MAX_WORKERS:
        raise ConfigError(f"count must be between 0 and {MAX_WORKERS}")
    current = _live_worker_ids(layout)
    if args.count > len(current):
        taken = {int(w[1:]) for w in current if w[1:].isdigit()}
        new: list[str] = []
        i = 0
        while len(current) + len(new) < args.count:
            if i not in taken:
                new.append(f"w{i}")
            i += 1
        for wid in new:
            spawn(layout, f"worker-{wid}", argv_of(layout, f"worker-{wid}"))
        layout.workers = current + new
        layout.save()
        _wait_workers(layout, set(new), time.monotonic() + args.timeout)
        print(f"added {len(new)} worker(s): {', '.join(new)}")
    elif args.count < len(current):
        gone = current[args.count :]
        layout.workers = current[: args.count]
        layout.save()  # first, so that the supervisor does not bring them back
        stop(args.run_dir, [f"worker-{w}" for w in gone], grace=5.0)
        print(f"removed {len(gone)} worker(s): {', '.join(gone)}")
    else:
        print(f"already {args.count} worker(s)")
    return 0
