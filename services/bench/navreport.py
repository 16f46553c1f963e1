"""``geonav bench report``: the paper's tables on a synthetic world, through the full stack.

One stack serves the world; the whole plan (:mod:`services.bench.budget`) is submitted at once
through the public REST API, repeat by repeat, and the orchestrator runs it first-in first-out. As
runs finish, the GeoNav ones' traces are read (stage ends for the goal-progress figure) and the
unsuccessful ones classified (:mod:`services.bench.taxonomy`) while the stack still holds their
state. Past the deadline, runs still queued are cancelled and the tables say so.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from services.bench import budget
from services.bench.campaign import DONE, DatasetEpisode, Progress, Run, result_rows, submit_all
from services.bench.navbench import NavPlan, ensure_world
from services.bench.stackrun import StackOptions, running
from services.bench.tables import STAGES, cell_id, stage_end_distances
from services.bench.taxonomy import GroundTruth, classify
from shared.clients.orchestrator import OrchestratorClient
from shared.errors import Conflict, GeoNavError
from shared.schemas import AgentKind, EpisodeState

LLM_ENV = "GEONAV_REASONER_LLM_BASE_URL"


@dataclass(frozen=True)
class WorldSpec:
    seed: int
    blocks: int

    @property
    def path(self) -> Path:
        return Path(".geonav/bench/worlds") / f"seed{self.seed}-b{self.blocks}"


@dataclass(frozen=True)
class NavSettings:
    """What a navigation report run is made of (full and quick differ only here)."""

    world: WorldSpec
    budget_s: float  # stack time for the episodes (the planner's budget)
    repeats: int  # Table 1 on test_unseen
    other_repeats: int  # every other cell
    max_steps: int = 200
    # Runs still queued at budget × grace are cancelled. 1.1 cut 12 hard runs when the shared machine
    # ran 13 % slower than the cost model (2026-12-13); a whole table is worth a few more minutes.
    grace: float = 1.4
    sample_seed: int = 0
    difficulties: tuple[str, ...] = budget.DIFFICULTIES  # the quick run keeps only "easy"


#: Seed 11 with 12 blocks has 154 test_unseen episodes (157 val_unseen, 74 val_seen).
#: 20 min of stack time: Table 1 on test_unseen 5 per difficulty × 5 repeats (180 runs on test episodes),
#: every other cell 1 per difficulty × 2 repeats, at the calibrated cost (about 19 min); see the report.
FULL = NavSettings(WorldSpec(seed=11, blocks=12), budget_s=1200.0, repeats=5, other_repeats=2)
QUICK = NavSettings(
    WorldSpec(seed=5, blocks=2), budget_s=50.0, repeats=2, other_repeats=2, max_steps=60, difficulties=("easy",)
)


async def episode_order(
    client: OrchestratorClient, seed: int
) -> tuple[dict[tuple[str, str], list[str]], dict[str, DatasetEpisode]]:
    """The seeded shuffle of each (split, difficulty), and every dataset episode by id."""
    index: dict[str, DatasetEpisode] = {}
    grouped: dict[tuple[str, str], list[str]] = {}
    maps = await client.maps()
    for m in maps.get("maps", []):
        listing = await client.map_episodes(m["name"])
        for e in listing.get("items", []):
            de = DatasetEpisode(e["id"], e["map_name"], e["split"], e["difficulty"], e["instruction"])
            index[de.id] = de
            if de.split in budget.SPLITS:
                grouped.setdefault((de.split, de.difficulty), []).append(de.id)
    return budget.sample(grouped, seed), index


def tags(plan: budget.Plan, order: dict[tuple[str, str], list[str]]) -> dict[tuple[str, str, int], list[str]]:
    """The cells that read each run."""
    out: dict[tuple[str, str, int], list[str]] = {}
    for c in plan.specs:
        for eid, _ in budget.cell_episodes(c, order):
            for repeat in range(c.repeats):
                out.setdefault((c.variant.label, eid, repeat), []).append(cell_id(c.table, c.split, c.variant.label))
    return out


class Artifacts:
    """Reads traces (and, for failures, trajectory and HSG) of finished GeoNav runs, two at a time."""

    def __init__(self, client: OrchestratorClient, world: Path) -> None:
        self.client = client
        self.truth = GroundTruth(world)
        self.stage_ends: dict[str, dict[str, float]] = {}
        self.errors = 0
        self._gate = asyncio.Semaphore(2)
        self._tasks: list[asyncio.Task[None]] = []

    def finished(self, run: Run) -> None:
        if run.request.agent is AgentKind.GEONAV and run.episode_id is not None:
            self._tasks.append(asyncio.get_running_loop().create_task(self._read(run)))

    async def _read(self, run: Run) -> None:
        assert run.episode_id is not None
        async with self._gate:
            view = run.view
            m = view.metrics if view else None
            trace = trajectory = hsg = None
            try:
                if m is not None:
                    trace = await self.client.trace(run.episode_id)
                    ends = stage_end_distances(trace.get("entries", []), m.distances)
                    if ends is not None:
                        self.stage_ends[run.episode_id] = ends
                if m is None or not m.success:
                    if m is not None:
                        trajectory = await self.client.trajectory(run.episode_id)
                        hsg = await self.client.hsg(run.episode_id)
                    run.failure = classify(
                        self.truth.of(run.episode.id),
                        view=view.json_dict() if view else None,
                        trace=trace,
                        trajectory=trajectory,
                        hsg=hsg,
                    )
            except (GeoNavError, ValueError):  # an unreadable artifact costs this run its extras only
                self.errors += 1

    async def wait(self) -> None:
        await asyncio.gather(*self._tasks)


async def wait_fifo(
    client: OrchestratorClient,
    runs: Sequence[Run],
    *,
    window: int,
    deadline: float,
    artifacts: Artifacts,
    progress: Progress | None,
    poll_s: float = 1.0,
) -> int:
    """Wait for every run; only the first ``window`` unfinished ones are polled (the queue is FIFO).

    Returns how many queued runs were cancelled at the deadline.
    """
    pending = [r for r in runs if r.episode_id is not None]
    cancelled = 0
    live: dict[str, Any] = {}
    while pending:
        if time.monotonic() > deadline and not cancelled:
            cancelled = await _cancel_queued(client, pending[window:])
        head = pending[: window if not cancelled else len(pending)]
        views = await asyncio.gather(*(client.episode(str(r.episode_id)) for r in head))
        done_ids = set()
        for run, view in zip(head, views, strict=True):
            live[view.id] = view
            if view.status in DONE:
                run.view = view
                if view.finished_at and view.started_at:
                    run.wall_s = (view.finished_at - view.started_at).total_seconds()
                done_ids.add(view.id)
                if view.status is not EpisodeState.CANCELLED:  # a failed run is classified too (run_error)
                    artifacts.finished(run)
        pending = [r for r in pending if r.episode_id not in done_ids]
        if progress is not None:
            progress(list(runs), live)
        if pending:
            await asyncio.sleep(poll_s)
    return cancelled


async def _cancel_queued(client: OrchestratorClient, runs: Sequence[Run]) -> int:
    n = 0
    for r in runs:
        if r.episode_id is None:
            continue
        with contextlib.suppress(Conflict):  # it finished meanwhile
            await client.cancel(r.episode_id)
            n += 1
    return n


def llm_configured(env: Sequence[str] = ()) -> bool:
    """Is an LLM endpoint configured, in this environment or in the stack's ``--env`` items?"""
    return bool(os.environ.get(LLM_ENV)) or any(e.startswith(f"{LLM_ENV}=") and e.split("=", 1)[1] for e in env)


async def campaign(
    url: str, nav: NavSettings, world: Path, parallel: int, *, llm: bool = False, quiet: bool = False
) -> dict[str, Any]:
    client = OrchestratorClient(url, timeout=60.0)
    try:
        everything, index = await episode_order(client, nav.sample_seed)
        order = {k: v for k, v in everything.items() if k[1] in nav.difficulties}
        plan = budget.plan(order, nav.budget_s, repeats=nav.repeats, other_repeats=nav.other_repeats, llm=llm)
        cells_of = tags(plan, order)
        runs = [
            Run(
                p.variant.request(p.dataset_episode, p.repeat, nav.max_steps),
                p.variant.label,
                index[p.dataset_episode],
                p.repeat,
            )
            for p in plan.runs
        ]
        if not quiet:
            print(
                f"navigation report: {len(runs)} runs planned, estimated {plan.estimate_s / 60:.1f} min "
                f"(budget {nav.budget_s / 60:.1f} min); sizes {asdict(plan.sizes)}",
                file=sys.stderr,
            )
        started = time.monotonic()
        await submit_all(client, runs)
        artifacts = Artifacts(client, world)
        cancelled = await wait_fifo(
            client,
            runs,
            window=parallel + 2,
            deadline=started + nav.budget_s * nav.grace,
            artifacts=artifacts,
            progress=None if quiet else Progress(),
        )
        await artifacts.wait()
        wall = time.monotonic() - started
    finally:
        await client.aclose()
    rows = result_rows(runs)
    for run, row in zip(runs, rows, strict=True):
        row["cells"] = cells_of.get((run.label, run.episode.id, run.repeat), [])
        if row.get("metrics"):
            row["metrics"].pop("distances", None)
        if run.episode_id in artifacts.stage_ends:
            row["stage_ends"] = {k: round(v, 2) for k, v in artifacts.stage_ends[run.episode_id].items()}
    steps = sum(r["metrics"]["steps"] for r in rows if r.get("metrics"))
    return {
        "plan": budget.describe(plan),
        "sizes": asdict(plan.sizes),
        "estimate_s": round(plan.estimate_s, 1),
        "budget_s": nav.budget_s,
        "runs": len(runs),
        "cancelled": cancelled,
        "artifact_errors": artifacts.errors,
        "wall_s": round(wall, 1),
        "steps": steps,
        "episodes_per_min": round(60.0 * sum(1 for r in runs if r.ok) / wall, 2) if wall > 0 else None,
        "steps_per_s": round(steps / wall, 2) if wall > 0 else None,
        "llm": llm,
        "world_episodes": {
            f"{s}/{d}": len(everything.get((s, d), [])) for s in budget.SPLITS for d in budget.DIFFICULTIES
        },
        "stages": list(STAGES),
        "rows": rows,
    }


def run(nav: NavSettings, opts: StackOptions, *, quiet: bool = False) -> dict[str, Any]:
    """Generate (or reuse) the world, start a stack on it, run the plan, stop the stack."""
    world = ensure_world(NavPlan(world=nav.world.path, seed=nav.world.seed, blocks=nav.world.blocks))
    started = time.monotonic()
    with running(world, opts) as layout:
        result = asyncio.run(
            campaign(layout.url("orchestrator"), nav, world, opts.parallel, llm=llm_configured(opts.env), quiet=quiet)
        )
    result["world"] = {"seed": nav.world.seed, "blocks": nav.world.blocks, "path": str(world)}
    result["max_steps"] = nav.max_steps
    result["repeats"] = nav.repeats
    result["other_repeats"] = nav.other_repeats
    result["stack"] = {"workers": opts.workers, "parallel": opts.parallel}
    result["total_wall_s"] = round(time.monotonic() - started, 1)
    return result
