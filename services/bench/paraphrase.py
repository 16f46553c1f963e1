"""``geonav bench paraphrase``: does Localize survive other words for the same constraint?

The synthetic describer says each constraint kind with a few fixed phrases, and rules can key on
them. This suite takes a world's episodes, rewrites *only* the phrase that expresses one kind
(hand-written rewrites, ``tests/fixtures/paraphrases.json``, schema :class:`ParaphraseSet`), and
scores the original and the rewritten text the same way ``geonav bench localize`` does
(:class:`services.bench.localize.Scorer`: the ground-truth scene graph, the offline parse and op
chain, memory's query). An episode enters a rewrite when its constraints include the rewrite's
kind and the pattern occurs in its text; every occurrence is replaced (the capital of a
sentence-initial match kept). Reported per kind and per rewrite family: episodes, Localize success
before and after, and the drop.
"""

from __future__ import annotations

import dataclasses
import json
import re
import time
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

from services.bench.localize import Scorer, default_parser
from services.reasoner.parsing import InstructionParser
from services.simulator.datasets.citynav import CityNavDataset
from services.simulator.synth.checker import Kind
from services.simulator.synth.combos import HELD_OUT
from services.simulator.world import Dataset, DatasetEpisode
from shared.schemas.vocab import Split

REPO = Path(__file__).resolve().parents[2]
PARAPHRASES = REPO / "tests" / "fixtures" / "paraphrases.json"


class Rewrite(BaseModel):
    """One hand-written rewrite of a phrase the describer uses for a kind."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    pattern: str = Field(min_length=1)  # case-insensitive Python regular expression
    rewrite: str = Field(min_length=1)  # its replacement; \\1 … are the pattern's groups
    family: str | None = None  # reported under this name (default: the rewrite)

    @field_validator("pattern")
    @classmethod
    def _compiles(cls, v: str) -> str:
        re.compile(v)
        return v

    @property
    def name(self) -> str:
        return self.family or self.rewrite

    @cached_property
    def regex(self) -> re.Pattern[str]:
        return re.compile(self.pattern, re.IGNORECASE)


class ParaphraseSet(BaseModel):
    """The fixture: rewrites per constraint kind of the synthetic generator."""

    model_config = ConfigDict(extra="forbid")

    about: str
    kinds: dict[Kind, list[Rewrite]]


def held_out_parts(family: str, style: str, voice: str) -> list[str]:
    """The parts of a combination that belong to the held-out one (never generated or scored here)."""
    return [
        p
        for p, h in zip((family, style, voice), (HELD_OUT.family, HELD_OUT.style, HELD_OUT.voice), strict=True)
        if p == h
    ]


def world_held_out_parts(world: Path) -> list[str]:
    """:func:`held_out_parts` of a dataset directory, from its manifest (none for a world without one)."""
    path = world / "manifest.json"
    if not path.exists():
        return []
    m = json.loads(path.read_text())
    parts = held_out_parts(str(m.get("family", "")), str(m.get("style", "")), str(m.get("voice", "")))
    return parts or (["held_out"] if m.get("held_out") else [])


def load_paraphrases(path: Path = PARAPHRASES) -> ParaphraseSet:
    return ParaphraseSet.model_validate_json(path.read_text(encoding="utf-8"))


def substitute(text: str, rw: Rewrite) -> str | None:
    """The text with every match of the pattern rewritten (None when the pattern does not occur)."""

    def repl(m: re.Match[str]) -> str:
        out = m.expand(rw.rewrite)
        return out[:1].upper() + out[1:] if m.group(0)[:1].isupper() else out

    new, n = rw.regex.subn(repl, text)
    return new if n else None


@dataclass(frozen=True)
class ParaphrasePlan:
    """What to score: a dataset directory (all splits by default), at most ``limit`` episodes a rewrite."""

    world: Path
    split: Split | None = None
    limit: int | None = None
    semantic: bool = True
    paraphrases: Path = PARAPHRASES


@dataclass
class ParaphraseRow:
    kind: str
    family: str
    episode_id: str
    before: bool
    after: bool

    def row(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _kinds(ep: DatasetEpisode) -> set[str]:
    return {str(c.get("kind")) for c in ep.constraints}


def score_paraphrases(
    dataset: Dataset,
    parser: InstructionParser,
    suite: ParaphraseSet,
    split: Split | None = None,
    limit: int | None = None,
) -> list[ParaphraseRow]:
    """Localize success of every eligible episode, as written and rewritten, per rewrite (id order)."""
    episodes = sorted(dataset.episodes(split=split), key=lambda e: e.episode_id)
    scorer = Scorer(dataset, parser)
    before: dict[str, bool] = {}
    rows: list[ParaphraseRow] = []
    for kind, rewrites in suite.kinds.items():
        with_kind = [e for e in episodes if kind.value in _kinds(e)]
        for rw in rewrites:
            taken = 0
            for ep in with_kind:
                new = substitute(ep.instruction, rw)
                if new is None or new == ep.instruction:
                    continue
                if ep.episode_id not in before:
                    before[ep.episode_id] = scorer.score(ep).success
                after = scorer.score(dataclasses.replace(ep, instruction=new)).success
                rows.append(ParaphraseRow(kind.value, rw.name, ep.episode_id, before[ep.episode_id], after))
                taken += 1
                if limit is not None and taken >= limit:
                    break
    return rows


def _rate(rows: Sequence[ParaphraseRow], attr: str) -> float:
    return round(sum(getattr(r, attr) for r in rows) / len(rows), 4) if rows else 0.0


def _block(rows: Sequence[ParaphraseRow]) -> dict[str, Any]:
    b, a = _rate(rows, "before"), _rate(rows, "after")
    return {"n": len(rows), "before": b, "after": a, "drop": round(b - a, 4)}


def summarise(rows: Sequence[ParaphraseRow], suite: ParaphraseSet | None = None) -> dict[str, Any]:
    """Per kind: all its rewrites together, and each family; kinds and families the world never offered
    (no eligible episode) are listed with n = 0 when the suite is given."""
    by: dict[str, dict[str, list[ParaphraseRow]]] = defaultdict(lambda: defaultdict(list))
    if suite is not None:
        for k, rws in suite.kinds.items():
            for rw in rws:
                by[k.value].setdefault(rw.name, [])
    for r in rows:
        by[r.kind][r.family].append(r)
    out: dict[str, Any] = {}
    for kind, fams in by.items():
        every = [r for rs in fams.values() for r in rs]
        out[kind] = {"all": _block(every), "families": {f: _block(rs) for f, rs in fams.items()}}
    return {"rows": len(rows), "by_kind": out}


def _pct(v: float) -> str:
    return f"{100 * v:.1f}"


def markdown(summary: Mapping[str, Any], header: str = "") -> str:
    lines = [header] if header else []
    lines += [
        "| kind | rewrite family | n | SR as written % | SR rewritten % | drop (pp) |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for kind, b in summary["by_kind"].items():
        a = b["all"]
        lines.append(f"| **{kind}** | all | {a['n']} | {_pct(a['before'])} | {_pct(a['after'])} | {_pct(a['drop'])} |")
        for fam, f in b["families"].items():
            if f["n"]:
                lines.append(
                    f"| {kind} | {fam} | {f['n']} | {_pct(f['before'])} | {_pct(f['after'])} | {_pct(f['drop'])} |"
                )
            else:
                lines.append(f"| {kind} | {fam} | 0 | – | – | – |")
    return "\n".join(lines)


@dataclass
class ParaphraseResult:
    rows: list[ParaphraseRow]
    summary: dict[str, Any]
    markdown: str


def run_paraphrase(plan: ParaphrasePlan, parser: InstructionParser | None = None) -> ParaphraseResult:
    t0 = time.perf_counter()
    parser = parser or default_parser(plan.semantic)
    suite = load_paraphrases(plan.paraphrases)
    dataset = CityNavDataset(plan.world, splits=None if plan.split is None else [plan.split])
    rows = score_paraphrases(dataset, parser, suite, plan.split, plan.limit)
    summary = summarise(rows, suite)
    split = "all" if plan.split is None else plan.split.value
    summary.update(world=str(plan.world), split=split, wall_s=round(time.perf_counter() - t0, 2))
    head = f"Paraphrase suite, Localize on ground truth: {plan.world} · {split} · {len(rows)} rewritten episodes\n"
    return ParaphraseResult(rows, summary, markdown(summary, head))


if __name__ == "__main__":  # python -m services.bench.paraphrase --seed N …  (same as geonav bench paraphrase)
    import sys

    from services.cli.main import main

    raise SystemExit(main(["bench", "paraphrase", *sys.argv[1:]]))
