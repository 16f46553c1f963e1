"""Section 2 of ``docs/benchmarks.md``: the speed report, rendered from ``perf``'s results.

Apart from the navigation half because the two read different results (:mod:`services.bench.perf`
vs the per-episode rows) and change for different reasons; :func:`speed` is a pure function of the
saved ``perf`` dict and the figures written beside the document.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from services.bench import figures, loopstats
from services.bench.docfmt import cores, ms, num, table
from services.bench.latency import COMPONENTS
from services.bench.transport import LOST_AFTER_S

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
        table(
            ["component", "median / p99 (ms)", "what it covers"],
            [[figures.LABELS[c], ms(comps.get(c)), WHAT[c]] for c in COMPONENTS]
            + [
                ["**step, total**", ms(comps.get("step_total")), "the sum"],
                ["step without the decision", ms(comps.get("critical_path")), "step request sent → ack"],
                ["one frame hop alone", ms(comps.get("frame_hop")), "observation stamped → at the probe"],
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
            table(["call", "median / p99 (ms)", "calls"], [[k, ms(v), str(v.get("n"))] for k, v in calls.items()]),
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
        table(
            ["", "median / p99 (ms)"],
            [
                ["render", ms(fl.get("render"))],
                ["detect", ms(fl.get("detect"))],
                ["memory apply", ms(fl.get("memory"))],
                ["**in-process step**", ms(fl.get("step"))],
                ["full stack step without the decision (§2.1)", ms(comps.get("critical_path"))],
                ["**ratio full stack / in-process (medians)**", f"{num(perf.get('floor_ratio'), 2)}×"],
            ],
        ),
    ]
    tr = perf.get("transport") or {}
    parts += [
        "",
        "### 2.3 Frame transport",
        f"A {tr.get('payload_bytes', 0):,}-byte frame (512×512 RGB, raw) echoed by another process, "
        f"{(tr.get('zenoh_round_trip') or {}).get('n')} round trips each, same payload, same run "
        "(`python -m services.bench.transport`)."
        + (
            f" {tr['zenoh_lost']} Zenoh frames did not come back within {LOST_AFTER_S:.0f} s and are left out: "
            "put with congestion control DROP, as the simulator puts its frames, they were dropped."
            if tr.get("zenoh_lost")
            else ""
        ),
        "",
        table(
            ["path", "round trip median / p99 (ms)"],
            [
                ["Zenoh (through the router, asyncio bridge)", ms(tr.get("zenoh_round_trip"))],
                ["HTTP (httpx → uvicorn/FastAPI)", ms(tr.get("http_round_trip"))],
                ["**ratio Zenoh / HTTP (medians)**", num(tr.get("ratio_zenoh_over_http_median"), 3)],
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
    parts += ["", "Time spent per phase (s): " + ", ".join(f"{k} {num(v, 0)}" for k, v in sorted(ph.items()))]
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
                num(s.get("build_s")),
                ms(s.get("merge")),
                ms(s.get("merge_naive")),
                f"{num(s.get('merge_ratio'))}×",
                ms(s.get("insert")),
                ms(s.get("insert_naive")),
                f"{num(s.get('insert_ratio'))}×",
                ms(s.get("chain4")),
                ms(s.get("chain4_naive")),
                f"{num(s.get('chain4_ratio'))}×",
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
            table(head, body),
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
            num(r["wall_s"]),
            num(r["episodes_per_min"], 2),
            num(r["steps_per_s"], 2),
            num(r["cores"], 2),
            ", ".join(f"{k} {num(v)}" for k, v in r.get("cpu_s_by_service", {}).items()),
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
            table(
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
            f"Speed-ups (episodes/min, same run): 1 → 2 workers {num(sp.get('workers_1_to_2'), 2)}×, "
            f"1 → 4 workers {num(sp.get('workers_1_to_4'), 2)}×, 1 → N episodes in flight "
            f"{num(sp.get('in_flight_1_to_n'), 2)}×. With {cores(perf)}, workers beyond the cores cannot add "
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
        [n, num(idle.get(n)), num((load.get(n) or {}).get("median_mib")), num((load.get(n) or {}).get("peak_mib"))]
        for n in names
    ]
    return "\n".join(
        [
            "VmRSS from /proc: idle right after start-up, and sampled every 0.5 s during §2.1 and §2.5 (under load).",
            "",
            table(["process", "idle (MiB)", "under load, median (MiB)", "under load, peak (MiB)"], body),
        ]
    )


def _proc_order(name: str) -> tuple[int, str]:
    order = ["router", "simulator", "perception", "memory", "reasoner", "orchestrator"]
    return (order.index(name), name) if name in order else (len(order), name)
