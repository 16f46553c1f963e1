"""``geonav bench matrix``: the generalisation matrix — every world combination, the same agents.

One row per combination (layout family × render style × annotator voice), each on freshly
generated worlds of the same seeds (several: one world's split is a few dozen episodes), their
whole ``test_unseen`` splits pooled, through the full stack. A row
is marked ``training`` when the tuning ledger lists its world, ``tuned`` when none of its parts is
held out, ``held-out`` for the declared combination,
and ``untuned`` when it shares a held-out part: those numbers were never tuned on either, but are
not the headline. Each combination's per-episode rows are written as soon as it finishes, and a
rerun skips the combinations already on disk, so an interrupted matrix loses nothing.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from services.bench.ledger import tuned_on
from services.bench.navbench import NavPlan, run_nav
from services.bench.stats import bootstrap_mean, wilson
from services.bench.worlds import world_dir
from services.simulator.synth.combos import HELD_OUT, Combination
from shared.errors import ConfigError

AGENTS = ("geonav", "greedy", "random")
#: The seeds ``make bench`` runs the matrix on: none is in the tuning ledger, none was looked at.
BENCH_SEEDS = (61, 67, 71)
#: test_unseen episodes of one 2-block world (25-30 measured): what the planner prices a world at.
EPISODES_PER_WORLD = 28


def fresh_seeds(seeds: Sequence[int], combos: Sequence[Combination], split: str = "test_unseen") -> None:
    """Refuse a seed the tuning ledger lists for any of these worlds: the bench's figures are held-out."""
    for seed in seeds:
        for c in combos:
            trained = tuned_on(seed, c, split)
            if trained:
                raise ConfigError(
                    f"seed {seed} is in the tuning ledger for {c.label} ({trained[0].what}): not a fresh seed"
                )


def default_combinations() -> list[Combination]:
    """Every family × style in the plain voice, each other voice on grid/classic, and the held-out one."""
    families, styles, voices = (
        ("grid", "suburban", "mixed"),
        ("classic", "summer", "overcast", "dusk"),
        (
            "local",
            "guide",
            "rambler",
        ),
    )
    combos = [Combination(f, s, "plain") for f in families for s in styles]
    combos += [Combination("grid", "classic", v) for v in voices]
    combos.append(HELD_OUT)
    return list(dict.fromkeys(combos))


def role_of(c: Combination, seed: int, split: str) -> str:
    """``held-out``, ``untuned`` (shares a held-out part), ``tuned``, or ``training`` (a ledger world)."""
    trained = tuned_on(seed, c, split)
    if c == HELD_OUT:
        if trained:
            raise ConfigError(f"the tuning ledger lists {c.label} seed {seed} ({trained[0].what}): not held-out")
        return "held-out"
    if trained:
        return "training"
    return "untuned" if c.held_out else "tuned"


@dataclass
class MatrixPlan:
    seeds: tuple[int, ...]
    blocks: int
    combos: list[Combination] = field(default_factory=default_combinations)
    agents: Sequence[str] = AGENTS
    split: str = "test_unseen"
    out: Path = Path(".geonav/bench/matrix")
    #: Episodes per difficulty for rows other than the headline ones (None: the whole split everywhere;
    #: what ``make bench`` uses — a cap is for wiring checks only).
    per_difficulty: int | None = None
    max_steps: int = 200
    difficulties: tuple[str, ...] = ("easy", "medium", "hard")

    def sample_of(self, c: Combination, role: str) -> int | None:
        """The headline rows (held-out, and the tuned reference ``grid/classic/plain``) always take the
        whole split; the others may be capped to fit a time budget (the table says which)."""
        return None if role == "held-out" or c == Combination() else self.per_difficulty


def _rows_path(plan: MatrixPlan, c: Combination, seed: int, per_difficulty: int | None) -> Path:
    cap = f"-n{per_difficulty}" if per_difficulty is not None else ""
    return plan.out / f"seed{seed}-b{plan.blocks}" / f"{c.family}-{c.style}-{c.voice}{cap}.jsonl"


def pooled_role(c: Combination, seeds: Sequence[int], split: str) -> str:
    """A row's role over its seeds: a ledger world among them makes the row ``training``."""
    roles = {role_of(c, seed, split) for seed in seeds}
    return "training" if "training" in roles else roles.pop()


def run_matrix(plan: MatrixPlan, args: argparse.Namespace) -> dict[str, Any]:
    started = time.monotonic()
    cells = []
    roles = {c: pooled_role(c, plan.seeds, plan.split) for c in plan.combos}  # refuses before any work
    for i, c in enumerate(plan.combos, 1):
        cap = plan.sample_of(c, roles[c])
        rows: list[dict[str, Any]] = []
        per_seed: dict[str, int] = {}
        for seed in plan.seeds:
            path = _rows_path(plan, c, seed, cap)
            if not path.exists():
                print(f"matrix {i}/{len(plan.combos)}: {c.label} seed {seed} ({roles[c]})", file=sys.stderr, flush=True)
                nav = NavPlan(
                    world=world_dir(seed, plan.blocks, c),
                    seed=seed,
                    blocks=plan.blocks,
                    combo=c,
                    split=plan.split,
                    difficulties=list(plan.difficulties),
                    per_difficulty=cap,
                    agents=list(plan.agents),
                    max_steps=plan.max_steps,
                )
                result = run_nav(nav, _stack_args(args, plan.out / "data"))
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(".partial")
                tmp.write_text("".join(json.dumps(r) + "\n" for r in result.rows))
                tmp.replace(path)
            mine = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
            per_seed[str(seed)] = len({r["dataset_episode"] for r in mine})
            rows += mine
        cell = summarise(c, roles[c], rows, plan.agents)
        cell["sample"] = "whole split" if cap is None else f"{cap} per difficulty"
        cell["episodes_per_seed"] = per_seed
        cells.append(cell)
    return {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "seeds": list(plan.seeds),
        "blocks": plan.blocks,
        "split": plan.split,
        "held_out": HELD_OUT.label,
        "cells": cells,
        "wall_s": round(time.monotonic() - started, 1),
    }


def _stack_args(args: argparse.Namespace, data_dir: Path) -> argparse.Namespace:
    """The stack flags with free ports resolved (as the reports do) and a data dir removed afterwards."""
    from services.bench.stackrun import free_block

    base = args.base_port or free_block(6)
    endpoint = args.endpoint or f"tcp/127.0.0.1:{base + 5}"
    shutil.rmtree(data_dir, ignore_errors=True)  # SQLite stores of the last combination (~70 KB per step)
    return argparse.Namespace(**{**vars(args), "base_port": base, "endpoint": endpoint, "data_dir": data_dir})


def summarise(c: Combination, role: str, rows: Sequence[dict[str, Any]], agents: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {"combination": c.label, "role": role, "agents": {}}
    for agent in agents:
        runs = [r for r in rows if r["label"] == agent]
        mine = [r for r in runs if r.get("metrics")]
        # A run that errored did not stop at the target: it counts as a failure in SR and SPL (n is
        # every episode of the split), and only NE, which needs a final position, leaves it out.
        sr = [1.0 if r.get("metrics") and r["metrics"]["success"] else 0.0 for r in runs]
        spl = [float(r["metrics"]["spl"]) if r.get("metrics") else 0.0 for r in runs]
        ne = [float(r["metrics"]["ne"]) for r in mine]
        k, n = int(sum(sr)), len(sr)
        lo, hi = wilson(k, n)
        failures: dict[str, int] = {}
        for r in rows:
            if r["label"] == agent and r.get("failure"):
                failures[r["failure"]] = failures.get(r["failure"], 0) + 1
        out["agents"][agent] = {
            "n": n,
            "successes": k,
            "sr": round(100 * k / n, 1) if n else None,
            "sr_ci": [round(100 * lo, 1), round(100 * hi, 1)] if n else None,
            "spl": round(100 * statistics.fmean(spl), 1) if spl else None,
            "spl_ci": [round(100 * v, 1) for v in bootstrap_mean(spl)] if spl else None,
            "ne_median_m": round(statistics.median(ne), 1) if ne else None,
            "ne_mean_m": round(statistics.fmean(ne), 1) if ne else None,
            "ne_ci": [round(v, 1) for v in bootstrap_mean(ne)] if ne else None,
            "failures": dict(sorted(failures.items())),
            "errors": len(runs) - len(mine),
        }
    return out
