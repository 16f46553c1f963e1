"""Run many episodes through the public REST API and collect their results.

Used by ``geonav run`` (the demo), ``geonav e2e`` (the end-to-end check) and ``geonav bench nav``:
all three go through the same orchestrator and runner a user would.
"""

from __future__ import annotations

import asyncio
import math
import random
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TextIO

from services.bench.stats import mean_std, wilson
from shared.clients.orchestrator import OrchestratorClient
from shared.errors import TooManyRequests
from shared.schemas import Ablation, AgentKind, EpisodeRequest, EpisodeState, EpisodeView

DONE = (EpisodeState.FINISHED, EpisodeState.FAILED, EpisodeState.CANCELLED)


@dataclass(frozen=True)
class DatasetEpisode:
    id: str
    map_name: str
    split: str
    difficulty: str
    instruction: str


@dataclass
class Run:
    """One submitted episode: what was asked and what came back."""

    request: EpisodeRequest
    label: str  # e.g. "geonav", "geonav no_hsg", "greedy"
    episode: DatasetEpisode
    repeat: int
    episode_id: str | None = None
    view: EpisodeView | None = None
    wall_s: float = 0.0
    failure: str | None = None  # the failure mode (services.bench.taxonomy) of an unsuccessful run

    @property
    def ok(self) -> bool:
        return self.view is not None and self.view.status is EpisodeState.FINISHED and self.view.metrics is not None


async def dataset_episodes(
    client: OrchestratorClient, *, split: str, difficulties: Sequence[str], per_difficulty: int | None, seed: int = 0
) -> list[DatasetEpisode]:
    """A deterministic sample of ``per_difficulty`` episodes of each difficulty over every map."""
    maps = await client.maps()
    found: dict[str, list[DatasetEpisode]] = {d: [] for d in difficulties}
    for m in maps.get("maps", []):
        for d in difficulties:
            listing = await client.map_episodes(m["name"], split=split, difficulty=d)
            for e in listing.get("items", []):
                found[d].append(DatasetEpisode(e["id"], e["map_name"], e["split"], e["difficulty"], e["instruction"]))
    rng = random.Random(seed)
    out: list[DatasetEpisode] = []
    for d in difficulties:
        items = sorted(found[d], key=lambda e: e.id)
        if per_difficulty is not None and len(items) > per_difficulty:
            items = sorted(rng.sample(items, per_difficulty), key=lambda e: e.id)
        out.extend(items)
    return out


def label_of(agent: AgentKind, ablations: Sequence[Ablation]) -> str:
    return " ".join([agent.value, *(a.value for a in ablations)])


async def submit_all(client: OrchestratorClient, runs: list[Run]) -> None:
    """Submit every run, waiting out 429s (the API's backpressure) with its Retry-After."""
    for run in runs:
        key = f"{run.label}|{run.episode.id}|{run.repeat}|{run.request.seed}|{time.time_ns()}"
        while True:
            try:
                accepted = await client.submit(run.request, idempotency_key=key)
                run.episode_id = accepted.id
                break
            except TooManyRequests as exc:
                await asyncio.sleep(min(exc.retry_after, 5.0))


async def wait_all(
    client: OrchestratorClient,
    runs: list[Run],
    *,
    on_progress: Callable[[list[Run], dict[str, EpisodeView]], None] | None = None,
    poll_s: float = 1.0,
    timeout_s: float = 3600.0,
) -> None:
    started = time.monotonic()
    pending = {r.episode_id: r for r in runs if r.episode_id}
    live: dict[str, EpisodeView] = {}
    while pending:
        if time.monotonic() - started > timeout_s:
            raise TimeoutError(f"{len(pending)} episode(s) still running after {timeout_s:.0f}s")
        views = await asyncio.gather(*(client.episode(eid) for eid in pending))
        for view in views:
            live[view.id] = view
            if view.status in DONE:
                run = pending.pop(view.id)
                run.view = view
                run.wall_s = (
                    (view.finished_at - view.started_at).total_seconds()
                    if view.finished_at and view.started_at
                    else 0.0
                )
        if on_progress is not None:
            on_progress(runs, live)
        if pending:
            await asyncio.sleep(poll_s)


# --- tables ---------------------------------------------------------------------------------


@dataclass
class Cell:
    ne: list[float] = field(default_factory=list)
    sr: list[float] = field(default_factory=list)
    osr: list[float] = field(default_factory=list)
    spl: list[float] = field(default_factory=list)
    n: int = 0
    failed: int = 0
    #: per dataset episode, its success in each repeat (the sample behind the interval)
    outcomes: dict[str, list[bool]] = field(default_factory=dict)

    def sr_interval(self) -> tuple[float, float] | None:
        """Wilson 95 % interval (in %) over the distinct episodes, each counted by its mean success over
        repeats: repeats of one episode share its difficulty, so they are not independent samples."""
        if not self.outcomes:
            return None
        k = sum(sum(v) / len(v) for v in self.outcomes.values())
        lo, hi = wilson(round(k), len(self.outcomes))
        return 100.0 * lo, 100.0 * hi


def aggregate(runs: Sequence[Run], key: Callable[[Run], tuple[str, ...]]) -> dict[tuple[str, ...], Cell]:
    """Per key: each metric averaged within a repeat, then mean ± std across repeats (the paper's way)."""
    by_key: dict[tuple[str, ...], dict[int, list[Run]]] = {}
    for r in runs:
        by_key.setdefault(key(r), {}).setdefault(r.repeat, []).append(r)
    out: dict[tuple[str, ...], Cell] = {}
    for k, repeats in by_key.items():
        cell = Cell()
        for rs in repeats.values():
            done = [r for r in rs if r.ok]
            cell.n += len(rs)
            cell.failed += len(rs) - len(done)
            if not done:
                continue
            ms = [r.view.metrics for r in done if r.view and r.view.metrics]
            for r, m in zip(done, ms, strict=True):
                cell.outcomes.setdefault(r.episode.id, []).append(m.success)
            cell.ne.append(sum(m.ne for m in ms) / len(ms))
            cell.sr.append(100.0 * sum(m.success for m in ms) / len(ms))
            cell.osr.append(100.0 * sum(m.oracle_success for m in ms) / len(ms))
            cell.spl.append(100.0 * sum(m.spl for m in ms) / len(ms))
        out[k] = cell
    return out


def fmt_ms(values: Sequence[float], digits: int = 1) -> str:
    m, s = mean_std(values)
    if math.isnan(m):
        return "–"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if len(values) > 1 else f"{m:.{digits}f}"


def table(cells: dict[tuple[str, ...], Cell], headers: Sequence[str]) -> str:
    """A Markdown table: key columns, then NE, SR (± the spread over repeats), its Wilson 95 % interval over
    episodes, OSR, SPL (%), runs."""
    cols = [*headers, "NE (m)", "SR (%)", "SR 95 % CI", "OSR (%)", "SPL (%)", "runs"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for k in sorted(cells):
        c = cells[k]
        failed = f" ({c.failed} failed)" if c.failed else ""
        ci = c.sr_interval()
        ci_text = f"{ci[0]:.0f}–{ci[1]:.0f} (n={len(c.outcomes)})" if ci else "–"
        row = [*k, fmt_ms(c.ne), fmt_ms(c.sr), ci_text, fmt_ms(c.osr), fmt_ms(c.spl), f"{c.n}{failed}"]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


# --- progress -------------------------------------------------------------------------------


class Progress:
    """A one-line progress bar on a TTY, a line every few seconds otherwise."""

    def __init__(self, out: TextIO = sys.stderr, every_s: float = 5.0) -> None:
        self.out = out
        self.tty = out.isatty()
        self.every_s = every_s
        self._last = 0.0

    def __call__(self, runs: list[Run], live: dict[str, EpisodeView]) -> None:
        done = sum(1 for r in runs if r.view is not None)
        total = len(runs)
        ok = [r for r in runs if r.ok]
        sr = 100.0 * sum(bool(r.view and r.view.metrics and r.view.metrics.success) for r in ok) / max(1, len(ok))
        running = [v for v in live.values() if v.status is EpisodeState.RUNNING]
        width = 30
        bar = "#" * round(width * done / max(1, total))
        head = f"[{bar:<{width}}] {done}/{total} done · {len(running)} running · SR so far {sr:.0f}%"
        detail = "  ".join(
            f"{v.id[-6:]}:{v.step}/{(v.stage or '-')[:3]}/{v.distance_to_goal:.0f}m"
            if v.distance_to_goal is not None
            else f"{v.id[-6:]}:{v.step}"
            for v in running[:4]
        )
        line = f"{head}  {detail}"
        if self.tty:
            self.out.write("\r\x1b[2K" + line[:200])
            if done == total:
                self.out.write("\n")
            self.out.flush()
        elif time.monotonic() - self._last >= self.every_s or done == total:
            self._last = time.monotonic()
            print(line, file=self.out, flush=True)


def result_rows(runs: Sequence[Run]) -> list[dict[str, Any]]:
    """Per-episode JSON rows (the JSONL of the reports)."""
    rows = []
    for r in runs:
        m = r.view.metrics if r.view else None
        rows.append(
            {
                "label": r.label,
                "agent": r.request.agent.value,
                "ablations": [a.value for a in r.request.ablations],
                "dataset_episode": r.episode.id,
                "map": r.episode.map_name,
                "split": r.episode.split,
                "difficulty": r.episode.difficulty,
                "repeat": r.repeat,
                "seed": r.request.seed,
                "altitude_m": r.request.altitude_m,
                "episode_id": r.episode_id,
                "status": r.view.status.value if r.view else None,
                "error": r.view.error if r.view else None,
                "metrics": m.json_dict() if m else None,
                "reasoner_calls": r.view.reasoner_calls if r.view else None,
                "failure": r.failure,
                "wall_s": round(r.wall_s, 3),
            }
        )
    return rows
