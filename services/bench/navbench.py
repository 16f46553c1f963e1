"""``geonav bench nav``: agents and ablations on a world's episodes, through the whole stack.

Every episode goes through the public REST API of a freshly started stack (router, five services,
perception workers as separate processes) serving the given world, so the numbers are those a user
gets. Repeats use different seeds (sensor noise of the frames and the random agent).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from services.bench import worlds
from services.bench.campaign import (
    Progress,
    Run,
    aggregate,
    dataset_episodes,
    label_of,
    result_rows,
    submit_all,
    table,
    wait_all,
)
from services.bench.taxonomy import MODES, GroundTruth, classify
from services.simulator.synth.combos import Combination
from shared.clients.orchestrator import OrchestratorClient
from shared.errors import ConfigError, GeoNavError
from shared.schemas import Ablation, AgentKind, EpisodeRequest


@dataclass
class NavPlan:
    world: Path
    seed: int | None = None
    blocks: int = 4
    combo: Combination = field(default_factory=Combination)
    split: str = "test_unseen"
    difficulties: list[str] = field(default_factory=lambda: ["easy", "medium", "hard"])
    per_difficulty: int | None = None
    agents: list[str] = field(default_factory=lambda: ["geonav", "greedy", "random"])
    ablation_sets: list[list[str]] = field(default_factory=list)
    repeats: int = 1
    altitude: float | None = None
    max_steps: int = 200


@dataclass
class NavResult:
    rows: list[dict[str, Any]]
    markdown: str
    runs: list[Run]
    failed: int
    wall_s: float


def ensure_world(plan: NavPlan) -> Path:
    """The world directory, generated from the seed (and combination) when it does not exist yet."""
    if (plan.world / "cityrefer").is_dir():
        return plan.world
    if plan.seed is None:
        raise ConfigError(f"{plan.world} does not exist")
    return worlds.ensure_world(plan.world, plan.seed, plan.blocks, plan.combo)


def build_runs(plan: NavPlan, episodes: list[Any]) -> list[Run]:
    variants: list[tuple[AgentKind, list[Ablation]]] = [(AgentKind(a), []) for a in plan.agents]
    for combo in plan.ablation_sets:
        variants.append((AgentKind.GEONAV, [Ablation(a) for a in combo]))
    runs = []
    for repeat in range(plan.repeats):
        for agent, ablations in variants:
            for e in episodes:
                req = EpisodeRequest(
                    dataset_episode=e.id,
                    agent=agent,
                    ablations=ablations,
                    seed=repeat,
                    altitude_m=plan.altitude,
                    max_steps=plan.max_steps,
                )
                runs.append(Run(req, label_of(agent, ablations), e, repeat))
    return runs


async def run_campaign(url: str, plan: NavPlan, *, quiet: bool = False) -> list[Run]:
    client = OrchestratorClient(url, timeout=60.0)
    try:
        episodes = await dataset_episodes(
            client, split=plan.split, difficulties=plan.difficulties, per_difficulty=plan.per_difficulty
        )
        if not episodes:
            raise ConfigError(f"no {plan.split} episodes in {plan.world}")
        runs = build_runs(plan, episodes)
        if not quiet:
            print(
                f"{len(runs)} runs: {len(episodes)} episodes × {len(runs) // len(episodes)} variants/repeats",
                file=sys.stderr,
            )
        await submit_all(client, runs)
        await wait_all(client, runs, on_progress=None if quiet else Progress(), timeout_s=6 * 3600)
        await classify_failures(client, plan.world, runs)
        return runs
    finally:
        await client.aclose()


async def classify_failures(client: OrchestratorClient, world: Path, runs: list[Run]) -> None:
    """Attach a failure mode to each unsuccessful GeoNav run (read while the stack still has its state)."""
    truth = GroundTruth(world)
    for run in runs:
        if run.request.agent is not AgentKind.GEONAV:
            continue
        m = run.view.metrics if run.view else None
        if m is not None and m.success:
            continue
        trace = trajectory = hsg = None
        if run.episode_id is not None and run.view is not None and run.view.metrics is not None:
            try:
                trace = await client.trace(run.episode_id)
                trajectory = await client.trajectory(run.episode_id)
                hsg = await client.hsg(run.episode_id)
            except GeoNavError:
                pass
        run.failure = classify(
            truth.of(run.episode.id),
            view=run.view.json_dict() if run.view else None,
            trace=trace,
            trajectory=trajectory,
            hsg=hsg,
        )


def failure_table(runs: list[Run]) -> str:
    counts: dict[str, dict[str, int]] = {}
    for r in runs:
        if r.failure is not None:
            counts.setdefault(r.label, {}).setdefault(r.failure, 0)
            counts[r.label][r.failure] += 1
    if not counts:
        return ""
    lines = ["| agent | " + " | ".join(MODES) + " |", "|" + "---|" * (len(MODES) + 1)]
    for label in sorted(counts):
        lines.append(f"| {label} | " + " | ".join(str(counts[label].get(m, 0)) for m in MODES) + " |")
    return "\n".join(lines)


def stack_for(world: Path, args: argparse.Namespace, extra_env: dict[str, str] | None = None) -> Any:
    from services.cli.stack import build_layout

    ns = argparse.Namespace(
        run_dir=args.run_dir,
        perception_workers=args.perception_workers,
        worker_backend="classical",
        endpoint=args.endpoint,
        base_port=args.base_port,
        data_dir=args.data_dir / time.strftime("%Y%m%d-%H%M%S"),
        env=list(args.env),
    )
    layout = build_layout(ns)
    layout.env.setdefault("GEONAV_SIMULATOR_WORLD_DIR", str(world.resolve()))
    layout.env.setdefault("GEONAV_ORCHESTRATOR_PARALLEL_EPISODES", str(args.parallel))
    layout.env.setdefault("GEONAV_ORCHESTRATOR_QUEUE_SIZE", "100000")
    for k, v in (extra_env or {}).items():
        layout.env[k] = v
    return layout


def run_nav(plan: NavPlan, args: argparse.Namespace) -> NavResult:
    from services.cli.stack import start_stack, stop_stack

    world = ensure_world(plan)
    plan.world = world
    layout = stack_for(world, args)
    started = time.monotonic()
    start_stack(layout, timeout=args.timeout, out=sys.stderr)
    try:
        runs = asyncio.run(run_campaign(layout.url("orchestrator"), plan))
    finally:
        stop_stack(layout.run_dir)
    wall = time.monotonic() - started
    by_diff = aggregate(runs, lambda r: (r.label, r.episode.difficulty))
    overall = aggregate(runs, lambda r: (r.label, plan.split))
    md = "\n\n".join(
        t
        for t in (table(overall, ["agent", "split"]), table(by_diff, ["agent", "difficulty"]), failure_table(runs))
        if t
    )
    failed = sum(1 for r in runs if not r.ok)
    return NavResult(result_rows(runs), md, runs, failed, wall)
