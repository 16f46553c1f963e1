"""``docs/benchmarks.md`` as a pure function of the saved results: same inputs, same bytes.

Layout: the headline numbers, the navigation report (the paper's Tables 1, 2, 3, 5, the goal-progress
figure, the failure taxonomy), the speed report (latency breakdown and in-process floor, transport,
HSG scaling, throughput, resident memory), then the per-service benchmark files with the command
that produced each. Missing halves render as a note, never as a crash.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from services.bench import figures, loopstats, machine, matrix_doc, tables
from services.bench.budget import DIFFICULTIES, SPLITS
from services.bench.latency import COMPONENTS
from services.bench.stats import mean_std

Row = Mapping[str, Any]

WHAT = {
    "sim": "step request sent → observation stamped by the simulator (request hop, dynamics, render, encode)",
    "transport": "observation stamped → detections published, minus the worker's time: the frame's hops "
    "(simulator → router → dispatcher → router → worker), queueing, the reply",
    "perception": "the worker's queue + classical detect (`DetectionBatch.latency_ms`)",
    "memory": "detections published → ack received: the batch's hop, its SQLite log append, the ack (the SCM + "
    "HSG apply follows the ack; a read of the episode waits for it)",
    "decision": "the agent's `next_action`: the reasoner/memory calls on the steps that make them, else a queue pop",
    "orchestration": "ack at the probe → the runner's step call returned (the ack's delivery and wake-up; "
    "slightly negative when the runner gets the ack before the probe)",
}


def machine_meta() -> dict[str, str]:
    return machine.describe()


def _f(v: Any, digits: int = 1, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{float(v):.{digits}f}{unit}"


def _ms(s: Mapping[str, Any] | None) -> str:
    """``median / p99 ms``."""
    if not s:
        return "–"
    return f"{_f(s.get('median_ms'), 2)} / {_f(s.get('p99_ms'), 2)}"


def _md(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines)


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
                    f"{_f(st.get('median_ms'))} ms median (p99 {_f(st.get('p99_ms'))} ms)",
                    f"{st.get('n', 0)} steps (§2.1)",
                ]
            )
        tr = perf.get("transport") or {}
        if tr:
            body.append(
                [
                    "512×512 frame round trip, Zenoh / HTTP (median)",
                    f"{_f(tr.get('ratio_zenoh_over_http_median'), 2)}",
                    f"Zenoh {_ms(tr.get('zenoh_round_trip'))} ms vs HTTP {_ms(tr.get('http_round_trip'))} ms (§2.3)",
                ]
            )
        at10k = _hsg_size(perf, 10_000)
        if at10k:
            body.append(
                [
                    "HSG at 10k nodes, naive / indexed (median)",
                    f"4-op chain {_f(at10k.get('chain4_ratio'))}×, merge {_f(at10k.get('merge_ratio'))}×, "
                    f"insert {_f(at10k.get('insert_ratio'))}×",
                    f"{at10k.get('object_nodes')} object nodes (§2.4)",
                ]
            )
        sp = perf.get("speedups") or {}
        if sp.get("workers_1_to_4") is not None:
            body.append(
                [
                    "episodes/min, 4 vs 1 perception workers",
                    f"{_f(sp.get('workers_1_to_4'), 2)}×",
                    f"on {_cores(perf)} (§2.5)",
                ]
            )
    if not body:
        return "(no results yet: run `make bench`)"
    return _md(["figure", "value", "from"], body)


def _cores(perf: Mapping[str, Any]) -> str:
    cpu = (perf.get("machine") or {}).get("cpu", "")
    m = re.search(r"\((\d+) cores\)", cpu)
    return f"{m.group(1)} CPU cores" if m else "this machine"


def _hsg_size(perf: Mapping[str, Any], nodes: int) -> Mapping[str, Any] | None:
    for s in (perf.get("hsg") or {}).get("sizes", []):
        if s.get("target_nodes") == nodes:
            return dict(s)
    return None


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
        _md(["split", *DIFFICULTIES], world_rows),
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
        f"{', '.join(nav.get('sections') or []) or '?'} in {_f(nav.get('wall_s'), 0)} s "
        f"({_f(nav.get('episodes_per_min'))} episodes/min, {_f(nav.get('steps_per_s'))} steps/s)"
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
        "landmark; the target never came into view; it did but no scene-graph node of a compatible class is "
        "near it; a node exists but Localize chose another; Localize chose the right spot but the UAV "
        "stopped more than 20 m away.",
        "",
        tables.failure_table(tables.failures(rows)),
        "",
        "### Per-episode results",
        f"One JSON line per run: `{nav.get('episodes_file', 'docs/benchmarks/nav_episodes.jsonl')}` "
        "(request, metrics without the per-pose distances, failure mode, stage ends, the cells it counts in).",
    ]
    return "\n".join(parts)


# --- speed ------------------------------------------------------------------------------------


def speed(perf: Mapping[str, Any] | None, written: Sequence[str]) -> str:
    if not perf:
        return "(the speed report has not been run yet: `geonav bench perf`)"
    lat = perf.get("latency") or {}
    comps = lat.get("components") or {}
    stack = perf.get("stack") or {}
    parts = [
        f"Stack: router, five services and {stack.get('workers')} perception workers as processes on free ports "
        "(what `geonav up` starts). Each figure is median / p99 unless said otherwise.",
        "",
        "### 2.1 Per-step latency breakdown",
        f"{lat.get('episodes')} GeoNav episodes ({lat.get('steps')} steps), one at a time, driven in-process by the "
        "orchestrator's own `EpisodeRunner` and `Backends` against the stack; a probe process on the router "
        "timestamps every observation, detection batch and ack (one host clock). The components add up to "
        "the step's wall time, step by step.",
        "",
        _md(
            ["component", "median / p99 (ms)", "what it covers"],
            [[figures.LABELS[c], _ms(comps.get(c)), WHAT[c]] for c in COMPONENTS]
            + [
                ["**step, total**", _ms(comps.get("step_total")), "the sum"],
                ["step without the decision", _ms(comps.get("critical_path")), "step request sent → ack"],
                ["one frame hop alone", _ms(comps.get("frame_hop")), "observation stamped → at the probe"],
            ],
        ),
    ]
    if figures.LATENCY in written:
        parts += ["", f"![latency breakdown](img/{figures.LATENCY})"]
    calls = lat.get("calls") or {}
    if calls:
        parts += [
            "",
            "Calls the agent made (per call):",
            "",
            _md(["call", "median / p99 (ms)", "calls"], [[k, _ms(v), str(v.get("n"))] for k, v in calls.items()]),
        ]
    parts += ["", "Event-loop lag per service:", "", loopstats.text(perf)]
    fl = perf.get("floor") or {}
    parts += [
        "",
        "### 2.2 In-process floor",
        f"The same {fl.get('steps')} steps (same episodes, seeds and actions) in one process: simulator step + "
        "render, classical detect (one OpenCV thread), SCM + HSG apply — no serialisation, no transport, no "
        "SQLite commit, no decision.",
        "",
        _md(
            ["", "median / p99 (ms)"],
            [
                ["render", _ms(fl.get("render"))],
                ["detect", _ms(fl.get("detect"))],
                ["memory apply", _ms(fl.get("memory"))],
                ["**in-process step**", _ms(fl.get("step"))],
                ["full stack step without the decision (§2.1)", _ms(comps.get("critical_path"))],
                ["**ratio full stack / in-process (medians)**", f"{_f(perf.get('floor_ratio'), 2)}×"],
            ],
        ),
    ]
    tr = perf.get("transport") or {}
    parts += [
        "",
        "### 2.3 Frame transport",
        f"A {tr.get('payload_bytes', 0):,}-byte frame (512×512 RGB, raw) echoed by another process, "
        f"{(tr.get('zenoh_round_trip') or {}).get('n')} round trips each, same payload, same run "
        "(`python -m services.bench.transport`).",
        "",
        _md(
            ["path", "round trip median / p99 (ms)"],
            [
                ["Zenoh (through the router, asyncio bridge)", _ms(tr.get("zenoh_round_trip"))],
                ["HTTP (httpx → uvicorn/FastAPI)", _ms(tr.get("http_round_trip"))],
                ["**ratio Zenoh / HTTP (medians)**", _f(tr.get("ratio_zenoh_over_http_median"), 3)],
            ],
        ),
        "",
        "### 2.4 HSG scaling",
        _hsg_text(perf),
    ]
    if figures.HSG in written:
        parts += ["", f"![HSG scaling](img/{figures.HSG})"]
    parts += ["", "### 2.5 Throughput", _throughput_text(perf)]
    if figures.THROUGHPUT in written:
        parts += ["", f"![throughput](img/{figures.THROUGHPUT})"]
    parts += ["", "### 2.6 Resident memory", _rss_text(perf)]
    ph = perf.get("phases_s") or {}
    parts += ["", "Time spent per phase (s): " + ", ".join(f"{k} {_f(v, 0)}" for k, v in sorted(ph.items()))]
    return "\n".join(parts)


def _hsg_text(perf: Mapping[str, Any]) -> str:
    sizes = (perf.get("hsg") or {}).get("sizes") or []
    if not sizes:
        return "(not measured)"
    body = []
    for s in sizes:
        smp = s.get("samples", {})
        body.append(
            [
                f"{s['object_nodes']:,}",
                f"{s.get('edges', 0):,}",
                _f(s.get("build_s")),
                _ms(s.get("merge")),
                _ms(s.get("merge_naive")),
                f"{_f(s.get('merge_ratio'))}×",
                _ms(s.get("insert")),
                _ms(s.get("insert_naive")),
                f"{_f(s.get('insert_ratio'))}×",
                _ms(s.get("chain4")),
                _ms(s.get("chain4_naive")),
                f"{_f(s.get('chain4_ratio'))}×",
                f"{smp.get('merge_detections')}/{smp.get('insert_detections')}/{smp.get('naive_detections')}, "
                f"{smp.get('chain_runs')}/{smp.get('naive_chain_runs')}",
            ]
        )
    head = [
        "object nodes",
        "edges",
        "build (s)",
        "merge (ms/det)",
        "merge naive",
        "ratio",
        "insert (ms/det)",
        "insert naive",
        "ratio",
        "4-op chain (ms)",
        "chain naive",
        "ratio",
        "samples: merges/inserts/naive dets, chains/naive chains",
    ]
    return "\n".join(
        [
            "The memory service's scene (`services/memory/bench.py`: parking lots of 6 rows × 30 cars on a road "
            "grid) at three sizes, in process. Insert-with-merge is timed per detection on frames of 30: "
            "re-sightings of known cars (merge) and cars of unseen lots (insert with every rule edge). The chain "
            "is name → contains → class → colour on one lot. The naive all-pairs baseline is the same graph "
            "with every spatial lookup a scan over all nodes and the chain's relations evaluated over all "
            "landmark–object pairs; it is timed on the same graph (no extrapolation), on fewer samples.",
            "",
            _md(head, body),
        ]
    )


def _throughput_text(perf: Mapping[str, Any]) -> str:
    tp = perf.get("throughput") or []
    if not tp:
        return "(not measured)"
    body = [
        [
            str(r["config"]),
            f"{r['finished']}/{r['episodes']}",
            str(r["steps"]),
            _f(r["wall_s"]),
            _f(r["episodes_per_min"], 2),
            _f(r["steps_per_s"], 2),
            _f(r["cores"], 2),
            ", ".join(f"{k} {_f(v)}" for k, v in r.get("cpu_s_by_service", {}).items()),
        ]
        for r in tp
    ]
    sp = perf.get("speedups") or {}
    return "\n".join(
        [
            f"The same {tp[0].get('episodes')} GeoNav test_unseen episodes (same seeds, hence the same "
            "trajectories) through the REST API in every configuration, each capped at "
            f"{(perf.get('settings') or {}).get('throughput_max_steps', '?')} steps (Navigate and the start of "
            "Search: the sweep costs four configurations, not four reports) — so steps/s is the figure that "
            "carries over to full episodes, and episodes/min is that of the capped ones. The client keeps N "
            "episodes in flight; the worker count is changed on the running stack with "
            "`geonav scale perception-worker N`. CPU from /proc for every process of the stack.",
            "",
            _md(
                [
                    "configuration",
                    "finished",
                    "steps",
                    "wall (s)",
                    "episodes/min",
                    "steps/s",
                    "CPU cores used",
                    "CPU s by service",
                ],
                body,
            ),
            "",
            f"Speed-ups (episodes/min, same run): 1 → 2 workers {_f(sp.get('workers_1_to_2'), 2)}×, "
            f"1 → 4 workers {_f(sp.get('workers_1_to_4'), 2)}×, 1 → N episodes in flight "
            f"{_f(sp.get('in_flight_1_to_n'), 2)}×. With {_cores(perf)}, workers beyond the cores cannot add "
            "compute; what they add is overlap (a frame waits less for a free worker).",
        ]
    )


def _rss_text(perf: Mapping[str, Any]) -> str:
    rss = perf.get("rss") or {}
    idle, load = rss.get("idle", {}), rss.get("load", {})
    names = sorted(set(idle) | set(load), key=_proc_order)
    if not names:
        return "(not measured)"
    body = [
        [n, _f(idle.get(n)), _f((load.get(n) or {}).get("median_mib")), _f((load.get(n) or {}).get("peak_mib"))]
        for n in names
    ]
    return "\n".join(
        [
            "VmRSS from /proc: idle right after start-up, and sampled every 0.5 s during §2.1 and §2.5 (under load).",
            "",
            _md(["process", "idle (MiB)", "under load, median (MiB)", "under load, peak (MiB)"], body),
        ]
    )


def _proc_order(name: str) -> tuple[int, str]:
    order = ["router", "simulator", "perception", "memory", "reasoner", "orchestrator"]
    return (order.index(name), name) if name in order else (len(order), name)


# --- per-service files ------------------------------------------------------------------------

_COMMAND = re.compile(r"(\.venv/bin/python -m [^\n`|#]+|python -m services\.[^\n`|#]+|deploy/bench_\w+\.py)")


def first_command(text: str) -> str | None:
    """The file's benchmark command: the first one naming a bench module, else the first command."""
    found = [m.group(1).strip() for m in _COMMAND.finditer(text)]
    return next((c for c in found if "bench" in c), found[0] if found else None)


def services_section(docs_dir: Path, out_dir: Path) -> str:
    """Links (relative to the document in ``out_dir``) to ``docs_dir/benchmarks/*.md``, with their commands."""
    folder = docs_dir / "benchmarks"
    items = []
    for f in sorted(folder.glob("*.md")) if folder.is_dir() else []:
        text = f.read_text(errors="replace")
        title = next((ln.lstrip("# ").strip() for ln in text.splitlines() if ln.startswith("#")), f.stem)
        command = first_command(text)
        cmd = f" — `{command}`" if command else ""
        link = Path(os.path.relpath(f.resolve(), out_dir.resolve())).as_posix()
        items.append(f"- [{title}]({link}){cmd}")
    if not items:
        return "(no per-service benchmark files)"
    return "\n".join(
        [
            "Each service's own measurements, with their machine and command, stay in their files:",
            "",
            *items,
        ]
    )


# --- the document -----------------------------------------------------------------------------


def plan_text(plan: Mapping[str, Any] | None) -> str:
    """What the planner measured and kept; every skipped section with what it would have cost."""
    if not plan:
        return "(no plan recorded: the results predate the planner)"
    lines = [
        f"The planner measured a slowdown of {_f(plan.get('slowdown'), 2)}× against the reference machine on "
        f"{plan.get('cores')} cores, ran {plan.get('workers')} perception workers and {plan.get('parallel')} "
        f"episodes in flight, and estimated {_f((plan.get('estimate_s') or 0) / 60, 0)} min of the "
        f"{_f((plan.get('budget_s') or 0) / 60, 0)} min budget. Sections run: "
        + ", ".join(f"`{k['name']}`" for k in plan.get("kept", []))
        + "."
    ]
    skipped = plan.get("skipped") or []
    if skipped:
        lines += ["", "**Skipped** (whole; their samples are never shrunk to fit):", ""]
        lines += [f"- {s['title']} (`{s['name']}`, about {_f(s['estimate_s'] / 60, 0)} min)" for s in skipped]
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
        plan_text(payload.get("plan")),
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
        "## 3. Per-service benchmarks",
        "",
        services_section(docs_dir, out_dir),
        "",
    ]
    return "\n".join(lines)
