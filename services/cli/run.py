"""``geonav run`` (the demo) and ``geonav e2e`` (the end-to-end check).

Foundation stage: ``run`` brings the stack up on the embedded defaults, reports its health and takes
it down again (also on Ctrl-C). Episodes through the REST API arrive with the orchestrator issue.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from shared.settings import DEFAULT_ROUTER_ENDPOINT


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    run = sub.add_parser("run", help="the demo: stack up on embedded defaults, report, stack down")
    run.add_argument("--run-dir", type=Path, default=Path(".geonav/run"))
    run.add_argument("--perception-workers", type=int, default=1)
    run.add_argument("--zenoh", dest="endpoint", default=DEFAULT_ROUTER_ENDPOINT)
    run.add_argument("--base-port", type=int, default=8101)
    run.add_argument("--data-dir", type=Path, default=Path(".geonav/data"))
    run.add_argument("--timeout", type=float, default=120.0)
    run.set_defaults(handler=_run, env=[], worker_backend="classical")


def _run(args: argparse.Namespace) -> int:
    from services.cli.stack import build_layout, stack_status, start_stack, stop_stack

    layout = build_layout(args)
    start_stack(layout, timeout=args.timeout)
    try:
        status = stack_status(layout.run_dir)
        print(json.dumps({name: s["health"] for name, s in status["services"].items()}, indent=2))
        print(f"perception workers alive: {', '.join(status['workers']) or 'none'}")
        unhealthy = [n for n, s in status["services"].items() if s["health"] != "ok"]
        return 1 if unhealthy else 0
    finally:
        stopped = stop_stack(layout.run_dir)
        print(f"stack down ({len(stopped)} processes stopped)")
