"""Worlds per render style for ``geonav perception eval --styles``: generated or given.

The evaluation composes the simulator's generator (:class:`SyntheticDataset`, imported lazily, as
:mod:`sim_frames` does for the loader and renderer): one world per style, same seed, family and
size, so the rows of the per-style report differ by the rendering only. The held-out style is
the one :data:`services.simulator.synth.combos.HELD_OUT` declares; a row on it is marked, and no
threshold may be tuned on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from shared.errors import InvalidInput


@dataclass(frozen=True)
class StyleWorld:
    style: str
    world: Path
    held_out: bool


def held_out_style() -> str:
    from services.simulator.synth.combos import HELD_OUT

    return HELD_OUT.style


def known_styles() -> list[str]:
    from services.simulator.synth.styles import STYLES

    return sorted(STYLES)


def generate_world(out: Path, *, seed: int, style: str, family: str, blocks: int, size_m: float) -> Path:
    """Write one generated world to ``out`` (reused when it already holds one)."""
    from services.simulator.datasets.writer import write_dataset
    from services.simulator.synth.combos import Combination
    from services.simulator.synth.generate import SyntheticDataset

    if out.is_dir() and any(out.iterdir()):
        return out
    combo = Combination(family=family, style=style).validated()
    ds = SyntheticDataset(seed=seed, blocks=blocks, size_m=size_m, sizes_path="auto", combo=combo)
    write_dataset(ds, out, force=True)
    return out


def style_worlds(
    styles: list[str],
    worlds: list[Path],
    *,
    seed: int | None,
    family: str,
    blocks: int,
    size_m: float,
    work: Path,
) -> list[StyleWorld]:
    """One world per style: ``worlds`` in the order of ``styles`` when given, else generated under ``work``."""
    known = known_styles()
    unknown = [s for s in styles if s not in known]
    if unknown:
        raise InvalidInput(f"unknown style {unknown[0]!r} (known: {', '.join(known)})")
    held = held_out_style()
    if worlds:
        if len(worlds) != len(styles):
            raise InvalidInput(f"--styles names {len(styles)} styles but {len(worlds)} --world directories are given")
        for w in worlds:
            if not w.is_dir():
                raise InvalidInput(f"--world {w} is not a directory")
        return [StyleWorld(s, w, s == held) for s, w in zip(styles, worlds, strict=True)]
    if seed is None:
        raise InvalidInput("--styles needs --seed (to generate the worlds) or one --world per style")
    out = []
    for s in styles:
        d = work / f"seed{seed}-{family}-{s}-b{blocks}-{size_m:g}m"
        out.append(
            StyleWorld(s, generate_world(d, seed=seed, style=s, family=family, blocks=blocks, size_m=size_m), s == held)
        )
    return out
