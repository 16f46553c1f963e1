"""The report's figures (``docs/img/bench_*.png``), drawn from the saved results with matplotlib (Agg)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from services.bench import plots
from services.bench.budget import DIFFICULTIES
from services.bench.latency import COMPONENTS
from services.bench.tables import STAGES

PROGRESS = "bench_goal_progress.png"
LATENCY = "bench_latency.png"
HSG = "bench_hsg_scaling.png"
THROUGHPUT = "bench_throughput.png"

LABELS = {
    "sim": "simulator step + render",
    "transport": "frame transport + dispatch",
    "perception": "perception (worker)",
    "memory": "memory update",
    "decision": "reasoner decision",
    "orchestration": "orchestration",
}


def progress(data: Mapping[str, Mapping[str, Any]], out: Path) -> None:
    """The paper's goal-progress figure: mean distance to the target at each stage's end."""
    series: dict[str, Sequence[float]] = {
        name: [float(data.get(d, {}).get(key, float("nan"))) for d in DIFFICULTIES]
        for name, key in (
            ("start", "start"),
            ("end of Navigate", "navigate"),
            ("end of Search", "search"),
            ("end of Localize", "localize"),
        )
    }
    groups = [f"{d} (n={data.get(d, {}).get('n', 0)})" for d in DIFFICULTIES]
    plots.grouped_bars(
        groups,
        series,
        ylabel="distance to target (m)",
        title="GeoNav: goal progress by stage (synthetic world)",
        out=out,
    )


def latency(components: Mapping[str, Mapping[str, float]], out: Path) -> None:
    """Median and p99 of each component of a step (horizontal bars, p99 as a tick)."""
    import matplotlib.pyplot as plt

    names = [c for c in COMPONENTS if c in components]
    med = [float(components[c]["median_ms"]) for c in names]
    p99 = [float(components[c]["p99_ms"]) for c in names]
    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=120)
    ys = range(len(names))
    ax.barh(list(ys), med, color="#3b7dd8", label="median")
    ax.plot(p99, list(ys), "|", color="black", ms=14, mew=2, label="p99")
    ax.set_yticks(list(ys), [LABELS.get(n, n) for n in names])
    ax.invert_yaxis()
    ax.set_xlabel("ms per step")
    ax.set_title("Per-step latency breakdown (one episode in flight)")
    ax.legend(loc="lower right")
    _save(fig, out)


def hsg(sizes: Sequence[Mapping[str, Any]], out: Path) -> None:
    """Per-detection merge/insert and the 4-op chain vs object nodes, indexed and naive (log-log)."""
    import matplotlib.pyplot as plt

    nodes = [int(s["object_nodes"]) for s in sizes]
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for key, colour, title in (
        ("merge", "#3b7dd8", "merge (re-sighting), per detection"),
        ("insert", "#21a05a", "insert (new object), per detection"),
        ("chain4", "#d8513b", "4-operation chain"),
    ):
        ax.plot(nodes, [float(s[key]["median_ms"]) for s in sizes], "o-", color=colour, label=f"{title}: indexed")
        ax.plot(nodes, [float(s[f"{key}_naive"]["median_ms"]) for s in sizes], "s--", color=colour, label="… naive")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("object nodes in the HSG")
    ax.set_ylabel("ms (median)")
    ax.set_title("HSG scaling: indexed vs naive all-pairs")
    ax.legend(fontsize=7)
    _save(fig, out)


def throughput(results: Sequence[Mapping[str, Any]], out: Path) -> None:
    """Episodes per minute per configuration, with the CPU cores the stack used."""
    import matplotlib.pyplot as plt

    names = [str(r["config"]) for r in results]
    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=120)
    xs = list(range(len(names)))
    ax.bar(xs, [float(r["episodes_per_min"]) for r in results], color="#3b7dd8")
    for x, r in zip(xs, results, strict=True):
        ax.annotate(f"{r['cores']:.2f} cores", (x, float(r["episodes_per_min"])), ha="center", va="bottom", fontsize=8)
    ax.set_xticks(xs, names, fontsize=8)
    ax.set_ylabel("episodes per minute")
    ax.set_title("Throughput through the REST API (same episodes in every configuration)")
    _save(fig, out)


def _save(fig: Any, out: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, metadata={"Software": None})
    plt.close(fig)


def write_all(perf: Mapping[str, Any] | None, progress_data: Mapping[str, Any] | None, img: Path) -> list[str]:
    """Every figure the results allow; returns the file names written."""
    written = []
    if progress_data and any(v.get("n") for v in progress_data.values()):
        progress(progress_data, img / PROGRESS)
        written.append(PROGRESS)
    if perf:
        comps = (perf.get("latency") or {}).get("components") or {}
        if comps:
            latency(comps, img / LATENCY)
            written.append(LATENCY)
        sizes = (perf.get("hsg") or {}).get("sizes") or []
        if sizes:
            hsg(sizes, img / HSG)
            written.append(HSG)
        if perf.get("throughput"):
            throughput(perf["throughput"], img / THROUGHPUT)
            written.append(THROUGHPUT)
    return written


STAGE_KEYS = ("start", *STAGES)
