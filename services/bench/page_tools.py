"""The measuring half of the per-service pages whose tool prints or writes JSON: deploy, memory,
reasoner, simulator, and Localize on ground truth (in process).

Each ``measure_*`` runs the command its page names and returns the tool's own figures untouched,
so the page renders what the tool measured and nothing else; a tool that fails raises (the page
keeps its last results file).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def _json_of(argv: list[str], timeout: float) -> dict[str, Any]:
    """The JSON object the tool prints; a failure says the tail of what the tool said on stderr."""
    done = subprocess.run(argv, capture_output=True, text=True, check=False, timeout=timeout)
    if done.returncode != 0:
        tail = " | ".join(done.stderr.strip().splitlines()[-3:])
        raise RuntimeError(f"{' '.join(argv[1:3])} exited with {done.returncode}: {tail}")
    data = json.loads(done.stdout)
    if not isinstance(data, dict):
        raise ValueError(f"{argv[2]} printed {type(data).__name__}, not an object")
    return data


def flat_table(figures: Mapping[str, Any]) -> str:
    """Every figure of a nested results dict as ``figure | value`` (keys joined by ``.``)."""
    rows: list[tuple[str, str]] = []

    def walk(prefix: str, v: Any) -> None:
        if isinstance(v, dict):
            for k in v:
                walk(f"{prefix}.{k}" if prefix else str(k), v[k])
        elif isinstance(v, (int, float, str, bool)) or v is None:
            rows.append((prefix, "–" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))))
        elif isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
            rows.append((prefix, ", ".join(f"{x:.4g}" if isinstance(x, float) else str(x) for x in v)))

    walk("", figures)
    return "\n".join(["| figure | value |", "|---|---|", *(f"| `{k}` | {v} |" for k, v in rows)])


# --- deploy: router hops, TLS, ACL ------------------------------------------------------------


def measure_deploy(quick: bool) -> dict[str, Any]:
    return _json_of([sys.executable, "deploy/bench_links.py", "--json", *(["--quick"] if quick else [])], 900)


def render_deploy(figures: Mapping[str, Any]) -> str:
    lines = ["| topology | payload | median RTT (µs) | p90 RTT (µs) |", "|---|---|---:|---:|"]
    for name, per_payload in figures.items():
        if isinstance(per_payload, dict):
            for label, f in per_payload.items():
                if isinstance(f, dict):
                    lines.append(f"| {name} | {label} | {f.get('median_us')} | {f.get('p90_us')} |")
    return "\n".join(lines)


# --- memory: HSG merge/insert/query, SCM render, store ----------------------------------------


def measure_memory(quick: bool) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "memory.json"
        argv = [sys.executable, "-m", "services.memory.bench", "--json", str(out), *(["--quick"] if quick else [])]
        subprocess.run(argv, capture_output=True, text=True, check=True, timeout=1800)
        data = json.loads(out.read_text())
    return data if isinstance(data, dict) else {}


# --- reasoner: parser accuracy and speed, decision latency, Search efficiency ------------------


def measure_reasoner(quick: bool) -> dict[str, Any]:
    """On the fresh seeds' worlds (as Localize), so the parser's accuracy is not a training number."""
    from services.bench.matrix import BENCH_SEEDS
    from services.bench.worlds import ensure_world, world_dir

    argv = [sys.executable, "-m", "services.reasoner.bench", *(["--quick"] if quick else [])]
    for seed in BENCH_SEEDS[:1] if quick else BENCH_SEEDS:
        argv += ["--world", str(ensure_world(world_dir(seed, 2), seed, 2))]
    return _json_of(argv, 1800)


# --- simulator: step + render, generation, loading, the service round trip --------------------


def measure_simulator(quick: bool) -> dict[str, Any]:
    return _json_of([sys.executable, "-m", "services.simulator.bench", *(["--quick"] if quick else [])], 1800)


# --- localize: parser → op chain → query on ground-truth graphs -------------------------------

LOCALIZE_SPLITS = ("test_unseen", "val_unseen")


def measure_localize(quick: bool) -> dict[str, Any]:
    from services.bench.localize import LocalizePlan, default_parser, run_localize
    from services.bench.matrix import BENCH_SEEDS
    from services.bench.worlds import ensure_world, world_dir
    from shared.schemas.vocab import Split

    parser = default_parser(not quick)
    out: dict[str, Any] = {"blocks": 2, "runs": []}
    for seed in BENCH_SEEDS[:1] if quick else BENCH_SEEDS:
        world = ensure_world(world_dir(seed, 2), seed, 2)
        for split in LOCALIZE_SPLITS:
            result = run_localize(LocalizePlan(world=world, split=Split(split), semantic=not quick), parser)
            out["runs"].append({"seed": seed, "split": split, "summary": result.summary})
    return out


def render_localize(figures: Mapping[str, Any]) -> str:
    from services.bench.localize import markdown

    parts = []
    for run in figures.get("runs", []):
        parts.append(markdown(run["summary"], f"### Seed {run['seed']}, {run['split']}\n"))
    return "\n\n".join(parts) or "(no runs)"
