"""``docs/benchmarks.md`` as a pure function of the saved results: same inputs, same bytes.

Layout: the headline numbers, the navigation report (the paper's Tables 1, 2, 3, 5, the goal-progress
figure, the failure taxonomy), the speed report (latency breakdown and in-process floor, transport,
HSG scaling, throughput, resident memory), then the per-service benchmark files with the command
that produced each. Missing halves render as a note, never as a crash.

The speed report is :mod:`services.bench.document_speed`, the number and table spelling shared by
both halves :mod:`services.bench.docfmt`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from services.bench import figures, machine, matrix_doc, scale_doc, tables
from services.bench.budget import DIFFICULTIES, SPLITS
from services.bench.docfmt import cores, hsg_size, ms, num, table
from services.bench.document_speed import speed
from services.bench.stats import mean_std

Row = Mapping[str, Any]


def machine_meta() -> dict[str, str]:
    return machine.describe()


def _sr_text(c: tables.CellStats) -> str:
    """SR with its Wilson 95 % interval over episodes; the spread over sensor-noise repeats apart."""
    ci = c.sr_ci()
    if ci is None or not c.sr:
        return f"{tables.fmt(c.sr)} %"
    mean = sum(c.sr) / len(c.sr)
    spread = f" (noise spread ± {mean_std(c.sr)[1]:.1f})" if len(c.sr) > 1 else ""
    return f"{mean:.1f} % [{ci[0]:.0f}–{ci[1]:.0f}]{spread}"


def _agents(nav: Mapping[str, Any]) -> list[str]:
    return ["random", "greedy", "geonav", *(["geonav llm"] if nav.get("llm") else [])]


# --- headline ---------------------------------------------------------------------------------


def headline(perf: Mapping[str, Any] | None, nav: Mapping[str, Any] | None, rows: Sequence[Row]) -> str:
    body: list[list[str]] = []
    if nav:
        for agent, c in tables.headline_sr(rows, _agents(nav)).items():
            body.append([f"SR on test_unseen, {agent}", _sr_text(c), f"{c.size} (Table 1)"])
    if perf:
        comps = (perf.get("latency") or {}).get("components") or {}
        st = comps.get("step_total")
        if st:
            body.append(
                [
                    "per-step wall time, full stack, one episode in flight",
                    f"{num(st.get('median_ms'))} ms median (p99 {num(st.get('p99_ms'))} ms)",
                    f"{st.get('n', 0)} steps (§2.1)",
                ]
            )
        tr = perf.get("transport") or {}
        if tr:
            body.append(
                [
                    "512×512 frame round trip, Zenoh / HTTP (median)",
                    f"{num(tr.get('ratio_zenoh_over_http_median'), 2)}",
                    f"Zenoh {ms(tr.get('zenoh_round_trip'))} ms vs HTTP {ms(tr.get('http_round_trip'))} ms (§2.3)",
                ]
            )
        at10k = hsg_size(perf, 10_000)
        if at10k:
            body.append(
                [
                    "HSG at 10k nodes, naive / indexed (median)",
                    f"4-op chain {num(at10k.get('chain4_ratio'))}×, merge {num(at10k.get('merge_ratio'))}×, "
                    f"insert {num(at10k.get('insert_ratio'))}×",
                    f"{at10k.get('object_nodes')} object nodes (§2.4)",
                ]
            )
        sp = perf.get("speedups") or {}
        if sp.get("workers_1_to_4") is not None:
            body.append(
                [
                    "episodes/min, 4 vs 1 perception workers",
                    f"{num(sp.get('workers_1_to_4'), 2)}×",
                    f"on {cores(perf)} (§2.5)",
                ]
            )
    if not body:
        return "(no results yet: run `make bench`)"
    return table(["figure", "value", "from"], body)


# --- navigation -------------------------------------------------------------------------------


def navigation(nav: Mapping[str, Any] | None, rows: Sequence[Row], written: Sequence[str]) -> str:
    if not nav:
        return "(the navigation report has not been run yet: `geonav bench report`)"
    w = nav.get("world", {})
    counts = nav.get("world_episodes", {})
    world_rows = [[s, *(str(counts.get(f"{s}/{d}", 0)) for d in DIFFICULTIES)] for s in SPLITS]
    agents = _agents(nav)
    parts = [
        "### Set-up",
        f"- **World**: synthetic, seed {w.get('seed')}, {w.get('blocks')} blocks of 400 m "
        f"(`geonav world generate --seed {w.get('seed')} --blocks {w.get('blocks')} --out {w.get('path')}`); "
        "the last half of the blocks are unseen (never in `train`) and feed val_unseen and test_unseen. "
        "Episodes per split and difficulty (easy < 120 m, medium 120–180 m, hard ≥ 180 m start→target):",
        "",
        table(["split", *DIFFICULTIES], world_rows),
        "",
        f"- **Agents**: random, greedy and GeoNav with the offline reasoner backend, classical perception, "
        f"{nav.get('stack', {}).get('workers')} perception workers, {nav.get('stack', {}).get('parallel')} episodes "
        f"in parallel, at most {nav.get('max_steps')} steps. "
        + (
            "GeoNav with the LLM backend (`geonav llm`) ran against `GEONAV_REASONER_LLM_BASE_URL`."
            if nav.get("llm")
            else "GeoNav with the LLM backend was **not run**: `GEONAV_REASONER_LLM_BASE_URL` was not set "
            "(set it and re-run to add the `geonav llm` rows)."
        ),
        "- **Intervals**: each figure is the mean over the cell's episodes (an episode counted once, by its "
        "mean over repeats) with a 95 % interval over episodes: Wilson for SR, percentile bootstrap for NE, "
        "OSR and SPL. The *SR noise spread* column is the std of the per-repeat SR where sensor-noise "
        "repeats ran (seeds 0, 1, …: the simulator's per-frame noise and the random agent): the sensitivity "
        "to sensor noise, not the sampling error.",
        f"- **Samples, never shrunk**: a cell is its whole split, or a seeded sample of {nav.get('sample', 150)} "
        "episodes (in proportion per difficulty) where the split is larger (`services/bench/budget.py`). "
        "The planner (`services/bench/planner.py`) measured the machine first and chose the workers, the "
        "episodes in flight and which sections run; a section that does not fit is skipped whole and "
        f"named under *Plan* above. This run: {nav.get('runs')} runs of the sections "
        f"{', '.join(nav.get('sections') or []) or '?'} in {num(nav.get('wall_s'), 0)} s "
        f"({num(nav.get('episodes_per_min'))} episodes/min, {num(nav.get('steps_per_s'))} steps/s)"
        + (f"; **{nav.get('cancelled')} queued runs were cancelled**" if nav.get("cancelled") else "")
        + ". Every table gives each cell's `episodes × repeats`. Cells of a split share its seeded "
        "episodes, so the plain GeoNav runs on val_seen are also Table 3's last row and Table 5's 50 m row.",
        "- **Reference column**: the GeoNav paper's numbers, from the real CityNav imagery (Cambridge and "
        "Birmingham) with GPT-4o — a different world and a different reasoner. They show the shape the "
        "tables should have, not a target for these values.",
        "",
        "### Table 1 — agents on the three splits",
        tables.table1(rows, agents),
        "",
        "### Table 2 — by difficulty (test_unseen)",
        tables.table2(rows, agents),
        "",
        "### Table 3 — module ablation (val_seen)",
        "SCM off = no map to the reasoner; HSG off = Localize picks the best detection near the landmark; "
        "MNS off = one Navigate stage, then the query.",
        "",
        tables.table3(rows),
        "",
        "### Table 5 — start altitude (val_seen)",
        "GSD = 2h / 512 px (the nadir camera sees a 2h-wide square).",
        "",
        tables.table5(rows),
        "",
        "### Goal progress",
    ]
    t1_geonav = [r for r in rows if any(c.startswith("t1|") and c.endswith("|geonav") for c in r.get("cells", []))]
    data = tables.progress(t1_geonav)
    if figures.PROGRESS in written:
        parts.append(f"![goal progress](img/{figures.PROGRESS})")
        parts.append("")
    parts += [
        "Mean distance to the target at the start and at the end of each stage, GeoNav, Table 1's runs "
        "(all splits). A stage ends where the next begins; a stage an episode skipped ends where the one "
        "before it ended.",
        "",
        tables.progress_table(data),
        "",
        "### Failure taxonomy",
        "Unsuccessful GeoNav runs (every repeat counts) by the first mode that explains them, in this "
        "order (`services/bench/taxonomy.py`): the run did not finish; the parse anchored on the wrong "
        "landmark (compared through the parser's own landmark grounding, so a repaired spelling is not "
        "wrong); the target never came into view (the camera footprint over the map's own ground level); it "
        "did but no scene-graph node of a compatible class is near it; a node exists but with none of the "
        "colours the parse asked for (colour filtered); the chain counts and Localize chose a neighbour of "
        "the target's class (counted wrong); the parse found a relation the chain could not carry "
        "(relation dropped); otherwise a node exists but Localize chose another (wrong node); Localize "
        "chose the right spot but the UAV stopped more than 20 m away. Runs classified before a mode "
        "existed count under the mode that then explained them.",
        "",
        tables.failure_table(tables.failures(rows)),
        "",
        "### Per-episode results",
        f"One JSON line per run: `{nav.get('episodes_file', 'docs/benchmarks/nav_episodes.jsonl')}` "
        "(request, metrics without the per-pose distances, failure mode, stage ends, the cells it counts in).",
    ]
    return "\n".join(parts)


# --- per-service files ------------------------------------------------------------------------

_COMMAND = re.compile(r"(\.venv/bin/python -m [^\n`|#]+|python -m services\.[^\n`|#]+|deploy/bench_\w+\.py)")


def first_command(text: str) -> str | None:
    """The file's benchmark command: the first one naming a bench module, else the first command."""
    found = [m.group(1).strip() for m in _COMMAND.finditer(text)]
    return next((c for c in found if "bench" in c), found[0] if found else None)


def _page_commands() -> dict[str, str]:
    """The measuring command each generated page names (its renderer's provenance line)."""
    from services.bench import pages

    return {p.name: p.command for p in pages.PAGES}


def services_section(docs_dir: Path, out_dir: Path) -> str:
    """Links (relative to the document in ``out_dir``) to ``docs_dir/benchmarks/*.md``, with their commands."""
    folder = docs_dir / "benchmarks"
    items = []
    for f in sorted(folder.glob("*.md")) if folder.is_dir() else []:
        text = f.read_text(errors="replace")
        title = next((ln.lstrip("# ").strip() for ln in text.splitlines() if ln.startswith("#")), f.stem)
        command = _page_commands().get(f.stem) or first_command(text)
        cmd = f" — `{command}`" if command else ""
        link = Path(os.path.relpath(f.resolve(), out_dir.resolve())).as_posix()
        items.append(f"- [{title}]({link}){cmd}")
    if not items:
        return "(no per-service benchmark files)"
    return "\n".join(
        [
            "Each service's own measurements, with their machine, load and command, each page rendered from the "
            "results file beside it by `geonav bench pages` (run by `make bench`):",
            "",
            *items,
        ]
    )


# --- the document -----------------------------------------------------------------------------


def plan_text(plan: Mapping[str, Any] | None, failed: Mapping[str, str] | None = None) -> str:
    """What the planner measured and kept; every skipped section with what it would have cost, and
    every section that failed (its figures below are those of its last good run, if any)."""
    if not plan:
        return "(no plan recorded: the results predate the planner)"
    replans = plan.get("replans") or []
    first = replans[0]["was"] if replans else plan.get("slowdown")
    lines = [
        f"The planner measured a slowdown of {num(first, 2)}× against the reference machine on "
        f"{plan.get('cores')} cores, ran {plan.get('workers')} perception workers and {plan.get('parallel')} "
        f"episodes in flight, and estimated {num((plan.get('estimate_s') or 0) / 60, 0)} min of the "
        f"{num((plan.get('budget_s') or 0) / 60, 0)} min budget. Sections run: "
        + ", ".join(f"`{k['name']}`" for k in plan.get("kept", []))
        + "."
    ]
    for r in replans:
        dropped = ", ".join(f"`{n}`" for n in r.get("dropped") or []) or "nothing"
        lines += [
            "",
            f"Re-planned after {', '.join(f'`{n}`' for n in r.get('after') or [])} "
            f"({num((r.get('spent_s') or 0) / 60, 0)} min in) at the slowdown that run showed, "
            f"{num(r.get('slowdown'), 2)}×: dropped {dropped}.",
        ]
    skipped = plan.get("skipped") or []
    if skipped:
        lines += ["", "**Skipped** (whole; their samples are never shrunk to fit):", ""]
        lines += [f"- {s['title']} (`{s['name']}`, about {num(s['estimate_s'] / 60, 0)} min)" for s in skipped]
    if failed:
        lines += ["", "**Failed** (the figures of these sections are from their last good run, if any):", ""]
        lines += [f"- `{name}`: {why}" for name, why in failed.items()]
    return "\n".join(lines)


def render(
    payload: Mapping[str, Any],
    rows: Sequence[Row],
    *,
    written: Sequence[str],
    out_dir: Path,
    docs_dir: Path = Path("docs"),
    minutes: float | None = None,
    kept: str = "",
) -> str:
    meta = payload.get("meta") or {}
    perf, nav = payload.get("perf"), payload.get("nav")
    quick = bool(meta.get("quick"))
    when = (perf or {}).get("machine", {}).get("date") or meta.get("date", "")
    mach = (perf or {}).get("machine") or meta
    banner = (
        "> **Quick run** (`geonav bench all --quick`): tiny samples and short episodes to check the machinery. "
        "These numbers are not the report.\n\n"
        if quick
        else ""
    )
    took = f" The last full run took {minutes:.0f} min." if minutes else ""
    lines = [
        "# Benchmarks",
        "",
        banner + f"Generated by `{'make bench-quick' if quick else 'make bench'}` "
        f"(`geonav bench all{' --quick' if quick else ''}`) on {when}.{took} "
        "Do not edit by hand: the document is rebuilt from `benchmarks/bench_results.json` and the "
        "per-episode JSONL by `services/bench/report.py`.",
        "",
        f"**Machine**: {mach.get('cpu', '?')}, {mach.get('memory', '?')} RAM, {mach.get('gpu', '?')}, "
        f"Python {mach.get('python', '?')}, {mach.get('os', '?')}. The machine is shared with other work, "
        "so timings are noisy; ratios are measured within one run.",
        "",
        "**Commands**: `make bench` (everything), `geonav bench perf` (section 2 only), `geonav bench report` "
        "(section 1 only), `make bench-quick` (a smoke run into `.geonav/bench/quick/`).",
        "",
        "## Headline",
        "",
        headline(perf, nav, rows),
        "",
        "## Plan",
        "",
        plan_text(payload.get("plan"), payload.get("failed")),
        "",
        "## 1. Navigation on synthetic worlds (`geonav bench report`)",
        "",
        navigation(nav, rows, written),
        "",
        "## 1b. Generalisation matrix (`geonav bench matrix`)",
        "",
        matrix_doc.section(out_dir),
        "",
        *([kept, ""] if kept else []),
        "## 2. Speed (`geonav bench perf`)",
        "",
        speed(perf, written),
        "",
        "## 2b. Orchestrator replicas (`geonav bench scale`)",
        "",
        scale_doc.section(out_dir),
        "",
        "## 3. Per-service benchmarks",
        "",
        services_section(docs_dir, out_dir),
        "",
    ]
    return "\n".join(lines)
