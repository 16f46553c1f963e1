"""The navigation report's tables, built from per-episode rows (the JSONL), so they can be rebuilt.

A row is one finished (or failed, or cancelled) episode run: ``campaign.result_rows`` plus the ids
of the cells that read it (``cells``) and, for GeoNav, the distance to the target at the end of each
stage (``stage_ends``). A cell's figure is the mean over its episodes (each episode counted once,
by its mean over repeats) with a 95 % interval over episodes — Wilson for SR, percentile bootstrap
for NE and SPL — because the sample of episodes is what the figure's error comes from. Repeats over
sensor noise, where they ran, give their own column: the std of the per-repeat SR. The paper's own
numbers sit in a reference column.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from services.bench import paper
from services.bench.budget import ABLATION_ROWS, ALTITUDES, DIFFICULTIES, SPLITS, altitude_variant
from services.bench.stats import bootstrap_mean, mean_std, wilson
from services.bench.taxonomy import MODES

Row = Mapping[str, Any]
STAGES = ("navigate", "search", "localize")
IMAGE_SIZE = 512  # the simulator's default frame: GSD = 2h / 512


def cell_id(table: str, split: str, label: str) -> str:
    return f"{table}|{split}|{label}"


@dataclass
class CellStats:
    """Mean ± std over repeats of NE (m), SR, OSR, SPL (%), with what the cell is made of."""

    ne: list[float] = field(default_factory=list)
    sr: list[float] = field(default_factory=list)
    osr: list[float] = field(default_factory=list)
    spl: list[float] = field(default_factory=list)
    episodes: int = 0  # distinct dataset episodes with at least one finished run
    repeats: int = 0  # repeats with at least one finished run
    runs: int = 0  # finished runs
    failed: int = 0  # runs that ended in an error
    cancelled: int = 0  # runs cancelled at the deadline (left out of the means)
    #: per dataset episode, its runs' (ne, success, oracle success, spl) over the repeats
    by_episode: dict[str, list[tuple[float, bool, bool, float]]] = field(default_factory=dict)

    def _per_episode(self, i: int) -> list[float]:
        return [sum(float(m[i]) for m in ms) / len(ms) for ms in self.by_episode.values()]

    def sr_ci(self) -> tuple[float, float] | None:
        """Wilson 95 % (in %) over distinct episodes, each counted by its mean success over repeats."""
        if not self.by_episode:
            return None
        lo, hi = wilson(round(sum(self._per_episode(1))), len(self.by_episode))
        return 100.0 * lo, 100.0 * hi

    def mean_ci(self, metric: str) -> tuple[float, float, float] | None:
        """Mean over episodes and its bootstrap 95 % interval, for ``ne`` (m) or ``spl`` / ``osr`` (%)."""
        i, scale = {"ne": (0, 1.0), "osr": (2, 100.0), "spl": (3, 100.0)}[metric]
        values = self._per_episode(i)
        if not values:
            return None
        lo, hi = bootstrap_mean(values)
        return scale * sum(values) / len(values), scale * lo, scale * hi

    @property
    def size(self) -> str:
        """``episodes × repeats`` (and what is missing)."""
        notes = []
        if self.failed:
            notes.append(f"{self.failed} failed")
        if self.cancelled:
            notes.append(f"{self.cancelled} cut at the deadline")
        extra = f" ({', '.join(notes)})" if notes else ""
        return f"{self.episodes} × {self.repeats}{extra}"


def aggregate(rows: Iterable[Row]) -> CellStats:
    """One cell from its rows: metrics averaged within a repeat, then mean ± std across repeats."""
    stats = CellStats()
    by_repeat: dict[int, list[Mapping[str, Any]]] = {}
    episodes: set[str] = set()
    for r in rows:
        status = r.get("status")
        if status == "cancelled":
            stats.cancelled += 1
            continue
        m = r.get("metrics")
        if status != "finished" or not m:
            stats.failed += 1
            continue
        by_repeat.setdefault(int(r["repeat"]), []).append(m)
        episodes.add(str(r["dataset_episode"]))
        stats.by_episode.setdefault(str(r["dataset_episode"]), []).append(
            (float(m["ne"]), bool(m["success"]), bool(m["oracle_success"]), float(m["spl"]))
        )
    for repeat in sorted(by_repeat):
        ms = by_repeat[repeat]
        stats.ne.append(sum(float(m["ne"]) for m in ms) / len(ms))
        stats.sr.append(100.0 * sum(bool(m["success"]) for m in ms) / len(ms))
        stats.osr.append(100.0 * sum(bool(m["oracle_success"]) for m in ms) / len(ms))
        stats.spl.append(100.0 * sum(float(m["spl"]) for m in ms) / len(ms))
        stats.runs += len(ms)
    stats.episodes, stats.repeats = len(episodes), len(by_repeat)
    return stats


def rows_of(rows: Iterable[Row], cell: str, difficulty: str | None = None) -> list[Row]:
    return [r for r in rows if cell in r.get("cells", ()) and (difficulty is None or r.get("difficulty") == difficulty)]


def fmt(values: Sequence[float], digits: int = 1) -> str:
    m, s = mean_std(values)
    if math.isnan(m):
        return "–"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if len(values) > 1 else f"{m:.{digits}f}"


def _with_ci(v: tuple[float, float, float] | None, digits: int = 1) -> str:
    return "–" if v is None else f"{v[0]:.{digits}f} [{v[1]:.{digits}f}–{v[2]:.{digits}f}]"


def sr_text(c: CellStats) -> str:
    """SR over episodes with its Wilson interval, e.g. ``52.0 [44–60]``."""
    ci = c.sr_ci()
    if ci is None:
        return "–"
    return f"{100.0 * sum(c._per_episode(1)) / len(c.by_episode):.1f} [{ci[0]:.0f}–{ci[1]:.0f}]"


def noise_text(c: CellStats) -> str:
    """The std of the per-repeat SR where more than one repeat ran (sensor noise), else ``–``."""
    return f"± {mean_std(c.sr)[1]:.1f}" if len(c.sr) > 1 else "–"


def _metric_cells(c: CellStats) -> list[str]:
    return [
        _with_ci(c.mean_ci("ne")),
        sr_text(c),
        _with_ci(c.mean_ci("osr")),
        _with_ci(c.mean_ci("spl")),
        noise_text(c),
    ]


def _md(header: Sequence[str], body: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


METRICS = ("NE (m) [95 % CI]", "SR (%) [95 % CI]", "OSR (%) [95 % CI]", "SPL (%) [95 % CI]", "SR noise spread (pp)")
REF = f"reference: {paper.SOURCE} — NE / SR / OSR / SPL"


def table1(rows: Sequence[Row], agents: Sequence[str]) -> str:
    """Agents × splits (the paper's Table 1)."""
    body = []
    for split in SPLITS:
        for agent in agents:
            c = aggregate(rows_of(rows, cell_id("t1", split, agent)))
            ref = paper.TABLE1.get(agent, {}).get(split)
            body.append([agent, split, *_metric_cells(c), c.size, paper.fmt(ref)])
    return _md(["agent", "split", *METRICS, "episodes × repeats", REF], body)


def table2(rows: Sequence[Row], agents: Sequence[str]) -> str:
    """Agents × difficulty on test_unseen (the paper's Table 2), from Table 1's test_unseen runs."""
    body = []
    for difficulty in DIFFICULTIES:
        for agent in agents:
            c = aggregate(rows_of(rows, cell_id("t1", "test_unseen", agent), difficulty))
            ref = paper.TABLE2.get(agent, {}).get(difficulty)
            body.append([agent, difficulty, *_metric_cells(c), c.size, paper.fmt(ref)])
    return _md(["agent", "difficulty", *METRICS, "episodes × repeats", REF], body)


def table3(rows: Sequence[Row]) -> str:
    """The module ablation on val_seen (the paper's Table 3, its five rows in its order)."""
    body = []
    for i, (name, on, variant) in enumerate(ABLATION_ROWS, start=1):
        c = aggregate(rows_of(rows, cell_id("t3", "val_seen", variant.label)))
        marks = ["✓" if m in on.split(", ") else "" for m in ("SCM", "HSG", "MNS")]
        body.append([str(i), *marks, variant.label, *_metric_cells(c), c.size, paper.fmt(paper.TABLE3.get(name))])
    return _md(["#", "SCM", "HSG", "MNS", "variant", *METRICS, "episodes × repeats", REF], body)


def gsd(altitude: float, image_size: int = IMAGE_SIZE) -> float:
    """Ground sample distance (m/px) of the nadir camera: a 2h-wide footprint over ``image_size`` px."""
    return 2.0 * altitude / image_size


def table5(rows: Sequence[Row]) -> str:
    """Start altitudes on val_seen (the paper's Table 5), with our GSD and the paper's."""
    body = []
    for alt in ALTITUDES:
        variant = altitude_variant(alt)
        c = aggregate(rows_of(rows, cell_id("t5", "val_seen", variant.label)))
        ref = paper.TABLE5.get(int(alt))
        ref_text = f"{ref[0]:.3g} / {ref[1]:g} / {ref[2]:g} / – / {ref[3]:g}" if ref else "–"
        body.append([f"{alt:g}", f"{gsd(alt):.3f}", variant.label, *_metric_cells(c), c.size, ref_text])
    return _md(
        [
            "altitude (m)",
            "GSD (m/px)",
            "variant",
            *METRICS,
            "episodes × repeats",
            f"reference: {paper.SOURCE} — GSD / NE / SR / OSR / SPL",
        ],
        body,
    )


# --- goal progress ----------------------------------------------------------------------------


def stage_end_distances(entries: Sequence[Mapping[str, Any]], distances: Sequence[float]) -> dict[str, float] | None:
    """Distance to the target at the start and at the end of each stage of one episode.

    ``entries`` is the episode's trace (its ``stage`` entries carry ``from``, ``to`` and ``step``);
    ``distances`` has one distance per pose, the start included, so ``distances[k]`` is the distance
    after step k. A stage ends at the step the agent last moves from it to another stage (a plan with
    two Navigate sub-goals ends Navigate with the second); the stage the episode ends in ends with
    it; a stage that never ran ends where the one before it ended (the UAV did not move for it).
    """
    if not distances:
        return None
    last = len(distances) - 1
    ends: dict[str, int] = {}
    current: str | None = None
    for e in entries:
        if e.get("kind") != "stage":
            continue
        data = e.get("data", {})
        step = min(last, max(0, int(data.get("step", 0))))
        prev = _stage(data.get("from"))
        now = _stage(data.get("to"))
        if prev is not None and prev != now:
            ends[prev] = step
        current = now or current
    if current is not None:
        ends[current] = last
    out = {"start": float(distances[0])}
    previous = "start"
    for stage in STAGES:
        out[stage] = float(distances[ends[stage]]) if stage in ends else out[previous]
        previous = stage
    return out


def _stage(value: Any) -> str | None:
    """A trace's stage name ("Navigate", as the schema spells it) in this module's spelling."""
    name = str(value).lower() if value else None
    return name if name in STAGES else None


def progress(rows: Iterable[Row]) -> dict[str, dict[str, Any]]:
    """Per difficulty: the mean distance at the start and at each stage's end, and how many runs."""
    acc: dict[str, list[Mapping[str, float]]] = {d: [] for d in DIFFICULTIES}
    for r in rows:
        ends = r.get("stage_ends")
        if ends and r.get("difficulty") in acc and r.get("status") == "finished":
            acc[str(r["difficulty"])].append(ends)
    out: dict[str, dict[str, Any]] = {}
    for d, items in acc.items():
        out[d] = {"n": len(items)}
        for key in ("start", *STAGES):
            vals = [float(i[key]) for i in items]
            out[d][key] = sum(vals) / len(vals) if vals else float("nan")
    return out


def progress_table(data: Mapping[str, Mapping[str, Any]]) -> str:
    body = []
    for d in DIFFICULTIES:
        p = data.get(d, {})
        cells = [_num(p.get(k)) for k in ("start", *STAGES)]
        body.append([d, *cells, str(p.get("n", 0))])
    return _md(
        ["difficulty", "start (m)", "end of Navigate (m)", "end of Search (m)", "end of Localize (m)", "runs"], body
    )


def _num(v: Any) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{float(v):.1f}"


# --- failures ---------------------------------------------------------------------------------


def failures(rows: Iterable[Row]) -> dict[str, dict[str, int]]:
    """Failure mode counts per variant label (unsuccessful GeoNav runs only)."""
    counts: dict[str, dict[str, int]] = {}
    for r in rows:
        mode = r.get("failure")
        if mode:
            counts.setdefault(str(r["label"]), {m: 0 for m in MODES})
            counts[str(r["label"])][str(mode)] = counts[str(r["label"])].get(str(mode), 0) + 1
    return dict(sorted(counts.items()))


def failure_table(counts: Mapping[str, Mapping[str, int]]) -> str:
    if not counts:
        return "(no unsuccessful GeoNav run)"
    body = [[label, *(str(c.get(m, 0)) for m in MODES), str(sum(c.values()))] for label, c in counts.items()]
    return _md(["variant", *MODES, "total"], body)


def headline_sr(rows: Sequence[Row], agents: Sequence[str]) -> dict[str, CellStats]:
    return {a: aggregate(rows_of(rows, cell_id("t1", "test_unseen", a))) for a in agents}
