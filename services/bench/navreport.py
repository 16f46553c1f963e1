"""``geonav bench report``: the paper's tables on a synthetic world, through the full stack.

One stack serves the world; the runs of the sections the planner kept (:mod:`services.bench.budget`,
:mod:`services.bench.planner`) are submitted at once through the public REST API, repeat by repeat,
and the orchestrator runs them first-in first-out. As runs finish, the GeoNav ones' traces are read
(stage ends for the goal-progress figure) and the unsuccessful ones classified
(:mod:`services.bench.taxonomy`) while the stack still holds their state. Nothing is cut at a
deadline: the planner chose what fits before the first run, and a cell is whole or absent.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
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
    noise_repeats: int = budget.NOISE_REPEATS  # runs per test_unseen episode when the noise section runs
    max_steps: int = 200
    sample_seed: int = 0
    difficulties: tuple[str, ...] = budget.DIFFICULTIES  # the quick run keeps only "easy"


#: Seed 11 with 12 blocks has 154 test_unseen episodes (157 val_unseen, 74 val_seen): a 150-episode
#: sample of each unseen split and the whole val_seen. The tuning ledger lists it (test_unseen), so
#: its tables are training numbers; the held-out figures are the matrix's.
FULL = NavSettings(WorldSpec(seed=11, blocks=12))
QUICK = NavSettings(WorldSpec(seed=5, blocks=2), noise_repeats=2, max_steps=40, difficulties=("easy",))


def counts_order(world: Path, difficulties: Sequence[str]) -> dict[tuple[str, str], list[str]]:
    """Placeholder ids with the world's episode counts per (split, difficulty), read from its files:
    what the planner needs to price the sections before a stack is up."""
    out = {}
    for s in budget.SPLITS:
        for d in difficulties:
            path = world / "citynav" / f"citynav_{s}_{d}.json"
            n = len(json.loads(path.read_text())) if path.exists() else 0
            out[(s, d)] = [f"{s}/{d}/{i}" for i in range(n)]
    return out


def planned_sections(nav: NavSettings, *, llm: bool) -> list[budget.NavSection]:
    return budget.sections(llm=llm, noise_repeats=nav.noise_repeats)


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


def tags(
    specs: Sequence[budget.CellSpec], order: dict[tuple[str, str], list[str]]
) -> dict[tuple[str, str, int], list[str]]:
    """The cells that read each run."""
    out: dict[tuple[str, str, int], list[str]] = {}
    for c in specs:
        for eid, _ in budget.cell_episodes(c, order):
            for repeat in range(c.first_repeat, c.first_repeat + c.repeats):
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
    url: str, nav: NavSettings, world: Path, parallel: int, kept: Sequence[str], *, quiet: bool = False
) -> dict[str, Any]:
    """The runs of the ``kept`` sections, whole; ``kept`` comes from the planner."""
    client = OrchestratorClient(url, timeout=60.0)
    model = budget.CostModel()
    try:
        everything, index = await episode_order(client, nav.sample_seed)
        order = {k: v for k, v in everything.items() if k[1] in nav.difficulties}
        chosen = [s for s in planned_sections(nav, llm="llm" in kept) if s.name in kept]
        specs = [c for s in chosen for c in s.specs]
        planned = budget.runs_of(specs, order)
        cells_of = tags(specs, order)
        runs = [
            Run(
                p.variant.request(p.dataset_episode, p.repeat, nav.max_steps),
                p.variant.label,
                index[p.dataset_episode],
                p.repeat,
            )
            for p in planned
        ]
        estimate = sum(model.run_s(p.variant) for p in planned)
        if not quiet:
            print(
                f"navigation report: sections {', '.join(s.name for s in chosen)}: {len(runs)} runs "
                f"({estimate / 60:.1f} min at the reference speed)",
                file=sys.stderr,
            )
        started = time.monotonic()
        await submit_all(client, runs)
        artifacts = Artifacts(client, world)
        cancelled = await wait_fifo(
            client,
            runs,
            window=parallel + 2,
            deadline=math.inf,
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
        "plan": budget.describe(specs, order),
        "sections": [s.name for s in chosen],
        "sample": budget.SAMPLE,
        "noise_repeats": nav.noise_repeats if "noise" in kept else 1,
        "estimate_s": round(estimate, 1),
        "runs": len(runs),
        "cancelled": cancelled,
        "artifact_errors": artifacts.errors,
        "wall_s": round(wall, 1),
        "steps": steps,
        "episodes_per_min": round(60.0 * sum(1 for r in runs if r.ok) / wall, 2) if wall > 0 else None,
        "steps_per_s": round(steps / wall, 2) if wall > 0 else None,
        "llm": "llm" in kept,
        "world_episodes": {
            f"{s}/{d}": len(everything.get((s, d), [])) for s in budget.SPLITS for d in budget.DIFFICULTIES
        },
        "stages": list(STAGES),
        "rows": rows,
    }


def run(nav: NavSettings, opts: StackOptions, kept: Sequence[str], *, quiet: bool = False) -> dict[str, Any]:
    """Generate (or reuse) the world, start a stack on it, run the kept sections, stop the stack."""
    world = ensure_world(NavPlan(world=nav.world.path, seed=nav.world.seed, blocks=nav.world.blocks))
    started = time.monotonic()
    with running(world, opts) as layout:
        result = asyncio.run(campaign(layout.url("orchestrator"), nav, world, opts.parallel, kept, quiet=quiet))
    result["world"] = {"seed": nav.world.seed, "blocks": nav.world.blocks, "path": str(world)}
    result["max_steps"] = nav.max_steps
    result["stack"] = {"workers": opts.workers, "parallel": opts.parallel}
    result["total_wall_s"] = round(time.monotonic() - started, 1)
    return result
