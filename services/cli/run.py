"""``geonav run`` (the demo) and ``geonav e2e`` (the end-to-end check), both through the REST API.

``run`` brings the stack up on the embedded defaults (synthetic city, classical perception, offline
reasoner), submits a handful of test_unseen episodes of each difficulty, shows live progress, prints
the metrics table, writes SCM PNGs, a trajectory plot and a JSON summary to ``runs/<timestamp>/`` and
takes the stack down — also on Ctrl-C. ``e2e`` runs a fixed set of at least 12 episodes and exits
non-zero if any of them did not finish with metrics.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from datetime import UTC, datetime
from pathlib import Path

from shared.settings import DEFAULT_ROUTER_ENDPOINT

DIFFICULTIES = ("easy", "medium", "hard")


def _stack_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run-dir", type=Path, default=Path(".geonav/run"), help="PID/log directory")
    p.add_argument("--perception-workers", type=int, default=2, help="perception workers (default 2)")
    p.add_argument("--zenoh", dest="endpoint", default=DEFAULT_ROUTER_ENDPOINT, help="router endpoint")
    p.add_argument("--base-port", type=int, default=8101, help="first of five HTTP ports")
    p.add_argument("--data-dir", type=Path, default=Path(".geonav/data"), help="services' data directory")
    p.add_argument("--timeout", type=float, default=240.0, help="seconds to wait for the stack to be healthy")
    p.add_argument("--split", default="test_unseen", help="dataset split (default test_unseen)")
    p.add_argument("--agent", default="geonav", choices=["geonav", "greedy", "random"])
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="extra environment")
    p.set_defaults(worker_backend="classical")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    run = sub.add_parser("run", help="the demo: stack up, episodes through the REST API, metrics, stack down")
    _stack_args(run)
    run.add_argument("--per-difficulty", type=int, default=2, help="episodes per difficulty (default 2)")
    run.add_argument("--out", type=Path, default=Path("runs"), help="where runs/<timestamp>/ goes")
    run.set_defaults(handler=_run)

    e2e = sub.add_parser("e2e", help="full stack, >= 12 episodes through the REST API, non-zero exit on any failure")
    _stack_args(e2e)
    e2e.add_argument("--per-difficulty", type=int, default=4, help="episodes per difficulty (default 4)")
    e2e.add_argument("--out", type=Path, default=None, help="also write the results here")
    e2e.set_defaults(handler=_e2e)


def _with_stack(args: argparse.Namespace, body: object) -> int:
    from services.cli.stack import build_layout, start_stack, stop_stack

    layout = build_layout(args)
    start_stack(layout, timeout=args.timeout)
    try:
        return int(asyncio.run(body(layout.url("orchestrator"), args)))  # type: ignore[operator]
    except KeyboardInterrupt:
        print("\ninterrupted: taking the stack down", file=sys.stderr)
        return 130
    finally:
        stopped = stop_stack(layout.run_dir)
        print(f"stack down ({len(stopped)} processes stopped)", file=sys.stderr)


async def _campaign(url: str, args: argparse.Namespace) -> list:  # type: ignore[type-arg]
    from services.bench.campaign import Progress, Run, dataset_episodes, submit_all, wait_all
    from shared.clients.orchestrator import OrchestratorClient
    from shared.errors import ConfigError
    from shared.schemas import AgentKind, EpisodeRequest

    client = OrchestratorClient(url, timeout=30.0)
    try:
        episodes = await dataset_episodes(
            client, split=args.split, difficulties=DIFFICULTIES, per_difficulty=args.per_difficulty
        )
        if not episodes:
            raise ConfigError(f"the served dataset has no {args.split} episodes")
        agent = AgentKind(args.agent)
        runs = [Run(EpisodeRequest(dataset_episode=e.id, agent=agent), agent.value, e, 0) for e in episodes]
        print(f"submitting {len(runs)} {args.split} episodes ({args.per_difficulty} per difficulty) …", file=sys.stderr)
        await submit_all(client, runs)
        await wait_all(client, runs, on_progress=Progress())
        return runs
    finally:
        await client.aclose()


def _print_table(runs: list) -> None:  # type: ignore[type-arg]
    from services.bench.campaign import aggregate, table

    print()
    print(table(aggregate(runs, lambda r: (r.label, r.episode.difficulty)), ["agent", "difficulty"]))
    print(table(aggregate(runs, lambda r: (r.label, "all")), ["agent", "split"]))


async def _demo(url: str, args: argparse.Namespace) -> int:
    from services.bench.campaign import result_rows
    from services.bench.plots import trajectories_over_orthophoto
    from shared.clients.orchestrator import OrchestratorClient

    runs = await _campaign(url, args)
    _print_table(runs)
    out = args.out / datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    client = OrchestratorClient(url, timeout=30.0)
    try:
        by_map: dict[str, list] = {}  # type: ignore[type-arg]
        for r in runs:
            if r.episode_id is None:
                continue
            (out / f"scm_{r.episode_id}.png").write_bytes(await client.scm_png(r.episode_id))
            traj = await client.trajectory(r.episode_id)
            ok = bool(r.view and r.view.metrics and r.view.metrics.success)
            by_map.setdefault(r.episode.map_name, []).append(
                ([p["pose"] for p in traj["points"]], ok, f"{r.episode.difficulty[0]}{r.episode_id[-4:]}")
            )
        for map_name, tracks in by_map.items():
            trajectories_over_orthophoto(
                await client.orthophoto(map_name),
                await client.priors(map_name),
                tracks,
                out / f"trajectories_{map_name}.png",
            )
    finally:
        await client.aclose()
    rows = result_rows(runs)
    (out / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    summary = {
        "episodes": len(rows),
        "finished": sum(r["status"] == "finished" for r in rows),
        "success": sum(bool(r["metrics"] and r["metrics"]["success"]) for r in rows),
        "rows": rows,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"\nwrote {out}/ (summary.json, episodes.jsonl, scm_*.png, trajectories_*.png)")
    return 0 if summary["finished"] == summary["episodes"] else 1


async def _check(url: str, args: argparse.Namespace) -> int:
    from services.bench.campaign import result_rows

    runs = await _campaign(url, args)
    _print_table(runs)
    bad = [r for r in runs if not r.ok]
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "e2e.jsonl").write_text("".join(json.dumps(r) + "\n" for r in result_rows(runs)))
    if len(runs) < 12:
        print(f"e2e: only {len(runs)} episodes available (need >= 12)", file=sys.stderr)
        return 1
    for r in bad:
        why = r.view.error if r.view else "never finished"
        print(f"e2e: {r.episode.id} ({r.episode_id}) did not finish with metrics: {why}", file=sys.stderr)
    print(f"e2e: {len(runs) - len(bad)}/{len(runs)} episodes finished with metrics", file=sys.stderr)
    return 1 if bad else 0


def _run(args: argparse.Namespace) -> int:
    return _with_stack(args, _demo)


def _e2e(args: argparse.Namespace) -> int:
    return _with_stack(args, _check)
