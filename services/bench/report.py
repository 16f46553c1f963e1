"""``geonav bench perf | report | all``: the speed report and the navigation report, one document.

- :func:`perf` measures the stack's speed (:mod:`services.bench.perf`);
- :func:`navigation` runs the paper's tables on a synthetic world (:mod:`services.bench.navreport`);
- :func:`write` turns both into ``docs/benchmarks.md`` and ``docs/img/bench_*.png``.

The figures are kept as JSON beside the document (``benchmarks/bench_results.json`` and the
per-episode ``benchmarks/nav_episodes.jsonl``), so running one half keeps the other half's last
numbers, and the document is a pure function of those files (a re-run diffs cleanly). ``--quick``
runs the same code on a tiny plan in a few minutes and writes to ``.geonav/bench/quick/`` unless
``--out`` says otherwise: its numbers are for checks, never for the report.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from services.bench import document, figures, tables
from services.bench.stackrun import StackOptions

QUICK_OUT = Path(".geonav/bench/quick")
RESULTS = "benchmarks/bench_results.json"
EPISODES = "benchmarks/nav_episodes.jsonl"
EPISODES_FALLBACK = Path(".geonav/bench/nav_episodes.jsonl")
MAX_JSONL_BYTES = 2_000_000


def out_dir(args: argparse.Namespace) -> Path:
    if args.out is not None:
        return Path(args.out)
    return QUICK_OUT if args.quick else Path("docs")


def stack_options(args: argparse.Namespace, *, workers: int | None = None, parallel: int | None = None) -> StackOptions:
    return StackOptions(
        run_dir=Path(args.run_dir),
        data_dir=Path(args.data_dir),  # the stack puts each start in its own timestamped folder
        workers=workers if workers is not None else args.perception_workers,
        parallel=parallel if parallel is not None else args.parallel,
        base_port=args.base_port,
        endpoint=args.endpoint,
        timeout=args.timeout,
        env=tuple(args.env),
    )


def perf(args: argparse.Namespace) -> dict[str, Any]:
    from services.bench import perf as perfmod
    from services.bench.navbench import NavPlan, ensure_world
    from services.bench.navreport import FULL, QUICK

    nav = QUICK if args.quick else FULL
    world = ensure_world(NavPlan(world=nav.world.path, seed=nav.world.seed, blocks=nav.world.blocks))
    return perfmod.run(world, stack_options(args), quick=args.quick)


def navigation(args: argparse.Namespace) -> dict[str, Any]:
    from services.bench.navreport import FULL, QUICK, run

    nav = QUICK if args.quick else FULL
    if args.nav_budget_s is not None:
        from dataclasses import replace

        nav = replace(nav, budget_s=float(args.nav_budget_s))
    return run(nav, stack_options(args))


def write(out: Path, results: dict[str, Any], *, quick: bool) -> Path:
    """Write (or refresh) the document, its JSON and its figures; the half not run keeps its last numbers."""
    out.mkdir(parents=True, exist_ok=True)
    saved = _load(out)
    perf_result = results.get("perf", saved.get("perf"))
    nav_result = dict(results["nav"]) if "nav" in results else saved.get("nav")
    rows: list[dict[str, Any]]
    if "nav" in results:
        rows = list(nav_result.pop("rows", [])) if nav_result else []
        episodes_path = _write_rows(out, rows)
        if nav_result is not None:
            nav_result["episodes_file"] = str(episodes_path)
    else:
        rows = _load_rows(out, nav_result)
    # A re-render (nothing run) keeps the machine and date the numbers were measured on.
    meta = saved["meta"] if not results and saved.get("meta") else {"quick": quick, **document.machine_meta()}
    payload = {"meta": meta, "perf": perf_result, "nav": nav_result}
    (out / RESULTS).parent.mkdir(parents=True, exist_ok=True)
    (out / RESULTS).write_text(json.dumps(payload, indent=1, sort_keys=True, default=str) + "\n")
    progress = tables.progress(
        [r for r in rows if any(c.startswith("t1|") and c.endswith("|geonav") for c in r.get("cells", []))]
    )
    written = figures.write_all(perf_result, progress, out / "img")
    minutes = (
        (perf_result or {}).get("phases_s", {}).get("total", 0.0) + (nav_result or {}).get("total_wall_s", 0.0)
    ) / 60.0
    text = document.render(payload, rows, written=written, out_dir=out, minutes=minutes or None)
    path = out / "benchmarks.md"
    path.write_text(text)
    print(f"wrote {path}", file=sys.stderr)
    if not quick and out.resolve() == Path("docs").resolve():
        from services.bench import readme

        if readme.update(out):
            print(f"updated the headline block of {readme.README}", file=sys.stderr)
    return path


def _load(out: Path) -> dict[str, Any]:
    path = out / RESULTS
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
    except ValueError:
        return {}
    return data if isinstance(data, dict) else {}


def _write_rows(out: Path, rows: list[dict[str, Any]]) -> Path:
    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in rows)
    path = out / EPISODES
    if len(text.encode()) > MAX_JSONL_BYTES:
        path.unlink(missing_ok=True)
        path = EPISODES_FALLBACK
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _load_rows(out: Path, nav: dict[str, Any] | None) -> list[dict[str, Any]]:
    candidates = [Path(nav["episodes_file"])] if nav and nav.get("episodes_file") else []
    candidates.append(out / EPISODES)
    for path in candidates:
        if path.exists():
            return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return []
