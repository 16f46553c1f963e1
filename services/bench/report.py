"""``geonav bench perf | report | all``: the speed report, the navigation report, the matrix, one document.

- :func:`plan` measures the machine and decides which sections run (:mod:`services.bench.planner`);
- :func:`perf` measures the stack's speed (:mod:`services.bench.perf`);
- :func:`navigation` runs the paper's tables on a synthetic world (:mod:`services.bench.navreport`);
- :func:`matrix` runs the generalisation matrix on the fresh seeds (:mod:`services.bench.matrix`);
- :func:`write` turns them into ``docs/benchmarks.md`` and ``docs/img/bench_*.png``.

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
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from services.bench import document, figures, planner, tables
from services.bench.stackrun import StackOptions

QUICK_OUT = Path(".geonav/bench/quick")
RESULTS = "benchmarks/bench_results.json"
EPISODES = "benchmarks/nav_episodes.jsonl"
EPISODES_FALLBACK = Path(".geonav/bench/nav_episodes.jsonl")
MAX_JSONL_BYTES = 2_000_000
#: ``make bench-quick``'s promise (issue 18): the required sections fit in it on the 2-core machine.
QUICK_LIMIT_S = 180.0
#: Section 1c (language on the real texts) is written by its own bench; a re-render carries it over.


def out_dir(args: argparse.Namespace) -> Path:
    if args.out is not None:
        return Path(args.out)
    return QUICK_OUT if args.quick else Path("docs")


def stack_options(args: argparse.Namespace, machine: planner.Machine | None = None) -> StackOptions:
    """The stack flags; workers and episodes in flight come from the machine unless given."""
    workers = args.perception_workers or (machine.workers if machine else 2)
    parallel = args.parallel or (machine.parallel if machine else 8)
    return StackOptions(
        run_dir=Path(args.run_dir),
        data_dir=Path(args.data_dir),  # the stack puts each start in its own timestamped folder
        workers=workers,
        parallel=parallel,
        base_port=args.base_port,
        endpoint=args.endpoint,
        timeout=args.timeout,
        env=tuple(args.env),
    )


def plan(args: argparse.Namespace) -> tuple[planner.Schedule, list[planner.Section]]:
    """Measure the machine, price every section of ``args.what``, keep what the budget holds."""
    from services.bench import fullplan
    from services.bench.navbench import NavPlan, ensure_world
    from services.bench.navreport import FULL, QUICK, llm_configured

    nav = QUICK if args.quick else FULL
    world = ensure_world(NavPlan(world=nav.world.path, seed=nav.world.seed, blocks=nav.world.blocks))
    m = fullplan.QUICK_MATRIX if args.quick else fullplan.FULL_MATRIX
    sections = fullplan.sections(nav, world, m, quick=args.quick, llm=llm_configured(args.env))
    wanted = {"perf": {"perf"}, "report": {s.name for s in sections} - {"perf", "pages", "scale"}}.get(args.what)
    if wanted is not None:
        sections = planner.only(wanted, sections)
    if args.quick and args.budget_s is None:
        # The required sections only: a few seconds of measured speed on a shared machine can read
        # 3× fast and would fill the 3 minutes with optional sections that then take 8.
        sections = [s for s in sections if s.required]
    budget_s = args.budget_s or (QUICK_LIMIT_S if args.quick else planner.DEFAULT_BUDGET_S)
    machine = planner.measure()
    schedule = planner.schedule(sections, budget_s, machine)
    if schedule.estimate_s > budget_s:
        print(f"bench plan: the required sections alone are estimated over {budget_s / 60:.0f} min", file=sys.stderr)
    print(
        f"bench plan: slowdown {machine.slowdown:.2f}× on {machine.cores} cores, {machine.workers} workers, "
        f"{machine.parallel} in flight; estimate {schedule.estimate_s / 60:.1f} min of {budget_s / 60:.0f}; "
        f"running {', '.join(schedule.kept)}"
        + (f"; skipped {', '.join(n for n, _, _ in schedule.skipped)}" if schedule.skipped else ""),
        file=sys.stderr,
    )
    return schedule, sections


#: Which sections each step of :func:`run_all` runs (the navigation step runs all its kept tables at once).
NAV_SECTIONS = ("t1_test", "t1_val", "t3", "t5", "noise", "llm")


def step_sections(step: str, kept: tuple[str, ...]) -> list[str]:
    if step == "t1_test":
        return [n for n in kept if n in NAV_SECTIONS]
    if step == "headline":
        return [n for n in kept if n == "headline" or n.startswith("matrix ")]
    return [step] if step in kept else []


def replanned(
    schedule: planner.Schedule,
    sections: list[planner.Section],
    done: list[str],
    ran: list[str],
    started: tuple[float, float],
) -> planner.Schedule:
    """The schedule re-priced on the speed the step just run showed (time the run, not the minute before);
    ``started`` is when the whole run and when this step began (monotonic seconds)."""
    now = time.monotonic()
    step_s = now - started[1]
    slowdown = planner.observed_slowdown(schedule, ran, step_s)
    new = planner.replan(schedule, sections, done, now - started[0], slowdown)
    dropped = new.replans[-1]["dropped"]
    print(
        f"bench re-plan after {', '.join(ran)}: {step_s / 60:.1f} min, slowdown {new.machine.slowdown:.2f}×"
        + (f"; dropped {', '.join(dropped)}" if dropped else "; everything still fits"),
        file=sys.stderr,
    )
    return new


def run_all(args: argparse.Namespace) -> tuple[Path, dict[str, str]]:
    """Plan, run every kept section, write the document; returns it and the sections that failed.

    A section that raises is recorded (in the results file and the document's plan) and the next one
    still runs: an hour of tables is not thrown away because one figure could not be measured, and
    the failed section keeps its last results where it has any.
    """
    schedule, sections = plan(args)
    target = out_dir(args)
    out: dict[str, Any] = {}
    failed: dict[str, str] = {}
    done: list[str] = []
    run_started = time.monotonic()
    steps: list[tuple[str, str, Callable[[], Any]]] = [
        ("perf", "perf", lambda: perf(args, schedule.machine)),
        ("t1_test", "nav", lambda: navigation(args, schedule)),
        ("headline", "", lambda: matrix(args, schedule, target)),
        ("scale", "", lambda: _scale(target, args.quick)),
        ("pages", "", lambda: _pages(target, args.quick)),
    ]
    for section, key, step in steps:
        if not schedule.runs(section):
            continue
        ran = step_sections(section, schedule.kept)
        started = time.monotonic()
        try:
            result = step()
        except Exception as e:  # recorded and reported; the other sections go on
            traceback.print_exc(file=sys.stderr)
            failed[section] = f"{type(e).__name__}: {e}".strip().rstrip(":")
            print(f"bench: section {section} failed ({failed[section]}); the others go on", file=sys.stderr)
            result = None
        done += ran
        if key and section not in failed:
            out[key] = result
        if section not in failed:
            schedule = replanned(schedule, sections, done, ran, (run_started, started))
    out["plan"] = schedule.describe()
    out["failed"] = failed
    return write(target, out, quick=args.quick), failed


def _scale(target: Path, quick: bool) -> None:
    """``geonav bench scale`` into ``target/benchmarks/scale.json`` (rendered with the rest by :func:`write`)."""
    from services.bench import pgcluster, scale, scale_doc

    if (why := pgcluster.unavailable_reason()) is not None:
        raise RuntimeError(why)  # recorded as the section's failure; its last results are kept
    scale_doc.save(target, {"quick": quick, **scale.run(scale.QUICK if quick else scale.FULL, *scale.RUN_DIRS)})


def _pages(target: Path, quick: bool) -> None:
    from services.bench import pages

    failed = [name for name, status in pages.run(target, quick=quick).items() if status == "failed"]
    if failed:
        raise RuntimeError(f"pages {', '.join(failed)} could not be measured (their last results are kept)")


def perf(args: argparse.Namespace, machine: planner.Machine | None = None) -> dict[str, Any]:
    from services.bench import perf as perfmod
    from services.bench.navbench import NavPlan, ensure_world
    from services.bench.navreport import FULL, QUICK

    nav = QUICK if args.quick else FULL
    world = ensure_world(NavPlan(world=nav.world.path, seed=nav.world.seed, blocks=nav.world.blocks))
    return perfmod.run(world, stack_options(args, machine), quick=args.quick)


def navigation(args: argparse.Namespace, schedule: planner.Schedule) -> dict[str, Any]:
    from services.bench.navreport import FULL, QUICK, run

    nav = QUICK if args.quick else FULL
    return run(nav, stack_options(args, schedule.machine), schedule.kept)


def matrix(args: argparse.Namespace, schedule: planner.Schedule, out: Path) -> Path:
    """The matrix rows the schedule kept, on the fresh seeds; its results file beside the document."""
    from services.bench import fullplan
    from services.bench.matrix import MatrixPlan, run_matrix
    from services.bench.matrix_doc import RESULTS

    m = fullplan.QUICK_MATRIX if args.quick else fullplan.FULL_MATRIX
    mplan = MatrixPlan(
        seeds=m.seeds,
        blocks=m.blocks,
        combos=fullplan.matrix_combos(schedule.kept, m),
        out=(QUICK_OUT if args.quick else Path(".geonav/bench")) / "matrix",
        max_steps=m.max_steps,
        difficulties=m.difficulties,
        agents=m.agent_names,
    )
    opts = stack_options(args, schedule.machine)
    margs = argparse.Namespace(**{**vars(args), "perception_workers": opts.workers, "parallel": opts.parallel})
    result = run_matrix(mplan, margs)
    result["command"] = "make bench" + ("-quick" if args.quick else "")
    result["label"] = "this make bench" + (" (quick)" if args.quick else "")
    path = out / RESULTS
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1) + "\n")
    return path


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
    plan_result = results.get("plan", saved.get("plan"))
    failed = results.get("failed", saved.get("failed")) or {}
    payload = {"meta": meta, "perf": perf_result, "nav": nav_result, "plan": plan_result, "failed": failed}
    kept = _kept_section(out)
    (out / RESULTS).parent.mkdir(parents=True, exist_ok=True)
    (out / RESULTS).write_text(json.dumps(payload, indent=1, sort_keys=True, default=str) + "\n")
    progress = tables.progress(
        [r for r in rows if any(c.startswith("t1|") and c.endswith("|geonav") for c in r.get("cells", []))]
    )
    written = figures.write_all(perf_result, progress, out / "img")
    minutes = (
        (perf_result or {}).get("phases_s", {}).get("total", 0.0) + (nav_result or {}).get("total_wall_s", 0.0)
    ) / 60.0
    text = document.render(payload, rows, written=written, out_dir=out, minutes=minutes or None, kept=kept)
    path = out / "benchmarks.md"
    path.write_text(text)
    print(f"wrote {path}", file=sys.stderr)
    if not quick and out.resolve() == Path("docs").resolve():
        from services.bench import readme

        if readme.update(out):
            print(f"updated the headline block of {readme.README}", file=sys.stderr)
    return path


def _kept_section(out: Path) -> str:
    """Section 1c, rendered from the language results files beside the document."""
    from services.bench import language_doc

    return language_doc.section(out).rstrip() if language_doc.results(out) else ""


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
