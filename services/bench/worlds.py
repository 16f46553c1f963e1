"""Benchmark worlds: where a seeded synthetic world lives on disk, and generating it once.

A world is named by everything that fixes its bytes (seed, blocks, family, style, voice), so two
benchmarks of different combinations never share a directory, and a rerun reuses what is there.
Generation writes to a temporary directory and renames it into place, so an interrupted run leaves
nothing half-written.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from services.simulator.synth.combos import Combination

ROOT = Path(".geonav/bench/worlds")


def world_dir(seed: int, blocks: int, combo: Combination | None = None) -> Path:
    """``seed{N}-b{K}`` for the default combination (the name earlier reports used), else with its parts."""
    c = combo or Combination()
    name = f"seed{seed}-b{blocks}"
    if c != Combination():
        name += f"-{c.family}-{c.style}-{c.voice}"
    return ROOT / name


def ensure_world(
    path: Path,
    seed: int,
    blocks: int,
    combo: Combination | None = None,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """The dataset directory, generated from the seed (and combination) when it holds no dataset yet."""
    if (path / "cityrefer").is_dir():
        return path
    from services.simulator.datasets.writer import write_dataset
    from services.simulator.synth.generate import SyntheticDataset

    c = (combo or Combination()).validated()
    say = progress or (lambda m: print(f"bench: {m}", file=sys.stderr, flush=True))
    say(f"generating synthetic world seed {seed} ({blocks} blocks, {c.label}) into {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_dataset(SyntheticDataset(seed=seed, blocks=blocks, combo=c, progress=say), path, progress=say)
    return path
