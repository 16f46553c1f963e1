"""``geonav bench ...``: benchmarks and the evaluation report (measured, never asserted by tests).

- ``bench nav``: episodes of a world through the full stack and the REST API, paper-style table.
- ``bench transport``: a 512×512 frame over Zenoh vs HTTP, same payload, same run.
- ``bench perf`` / ``bench report`` / ``bench all``: the speed report and the navigation report that
  ``make bench`` writes to docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import Any

from services.cli.bench_report import matrix as _matrix
from services.cli.bench_report import pages as _pages
from services.cli.bench_report import readme as _readme
from services.cli.bench_report import report as _report
from services.cli.combos import add_combination_args, combination_of
from shared.errors import ConfigError

DIFFICULTIES = ("easy", "medium", "hard")


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    bench = sub.add_parser("bench", help="benchmarks and the evaluation report")
    bsub = bench.add_subparsers(dest="bench", metavar="WHAT", required=True)

    nav = bsub.add_parser("nav", help="navigation metrics of agents/ablations through the full stack")
    src = nav.add_mutually_exclusive_group(required=True)
    src.add_argument("--world", type=Path, help="a dataset directory in the CityNav layout")
    src.add_argument("--seed", type=int, help="generate a synthetic world with this seed")
    nav.add_argument("--blocks", type=int, default=4, help="blocks of a generated world (default 4)")
    add_combination_args(nav)
    nav.add_argument("--split", default="test_unseen")
    nav.add_argument("--difficulty", default="easy,medium,hard", help="comma list (default all three)")
    nav.add_argument("--episodes", type=int, default=None, help="episodes per difficulty (default: all)")
    nav.add_argument("--agents", default="geonav,greedy,random", help="comma list of agents")
    nav.add_argument(
        "--ablations", default="", help="comma list of ablation sets for geonav, '+'-joined, e.g. no_scm,no_hsg+no_mns"
    )
    nav.add_argument("--repeats", type=int, default=1, help="repeats with different seeds (mean ± std)")
    nav.add_argument("--altitude", type=float, default=None, help="start altitude above ground (m)")
    nav.add_argument("--json", dest="json_out", type=Path, default=None, help="write per-episode rows here")
    _stack_flags(nav)
    nav.set_defaults(handler=_nav)

    loc = bsub.add_parser(
        "localize",
        help="parser → op chain → scene-graph query on ground-truth scene graphs (Localize accuracy)",
        description="For every episode of a split: a scene graph built from the ground-truth objects as if "
        "perception were perfect, the offline parse and op chain of the description, the memory service's "
        "query; scored per constraint kind and per template.",
    )
    _world_source_flags(loc, split="test_unseen", what="score")
    loc.add_argument(
        "--radius", type=float, default=None, help="only objects within this many metres of the anchor landmark"
    )
    loc.add_argument("--limit", type=int, default=None, help="only the first N episodes")
    loc.add_argument("--no-semantic", action="store_true", help="parse without MiniLM (unknown nouns stay unknown)")
    loc.add_argument("--failures", type=int, default=0, help="print the chain and trace of N failures")
    loc.add_argument("--json", dest="json_out", type=Path, default=None, help="write the summary and rows here")
    loc.set_defaults(handler=_localize)

    lang = bsub.add_parser(
        "language",
        help="real CityNav descriptions: how often the op chain carries each labelled relation",
        description="Parses the real descriptions of ../shared/realdata with the offline parser and scores the op "
        "chains against the hand labels (tests/fixtures/realdata_relation_labels.json): per relation kind, carried "
        "(right kind, right anchor) and present (right kind); target class, colours and landmarks.",
    )
    lang.add_argument("--texts", type=Path, default=None, help="the real descriptions (default ../shared/realdata)")
    lang.add_argument("--labels", type=Path, default=None, help="the hand labels (default: the repository's fixture)")
    lang.add_argument("--no-semantic", action="store_true", help="parse without MiniLM (unknown nouns stay unknown)")
    lang.add_argument("--misses", default=None, metavar="KIND", help="list the ids and chains that miss KIND")
    lang.add_argument("--json", dest="json_out", type=Path, default=None, help="write the summary and rows here")
    lang.add_argument(
        "--docs",
        type=Path,
        default=None,
        help="write DOCS/benchmarks/language-TAG.json and re-render section 1c of DOCS/benchmarks.md",
    )
    lang.add_argument("--tag", default="latest", help="name of the results file with --docs (default latest)")
    lang.add_argument("--label", default=None, help="what the run measures, shown in the section")
    lang.set_defaults(handler=_language)

    para = bsub.add_parser(
        "paraphrase",
        help="Localize on ground truth with each constraint's phrase rewritten by hand (per rewrite family)",
        description="For the episodes of a synthetic world whose description says a constraint kind with the "
        "phrase a rewrite of tests/fixtures/paraphrases.json matches: Localize success on the ground-truth scene "
        "graph as written and rewritten, per kind and rewrite family.",
    )
    _world_source_flags(para, split="all", what="rewrite")
    para.add_argument("--limit", type=int, default=None, help="at most N episodes per rewrite")
    para.add_argument("--paraphrases", type=Path, default=None, help="the rewrites (default: the repository's)")
    para.add_argument("--no-semantic", action="store_true", help="parse without MiniLM (unknown nouns stay unknown)")
    para.add_argument("--json", dest="json_out", type=Path, default=None, help="write the summary and rows here")
    para.set_defaults(handler=_paraphrase)

    ld = bsub.add_parser(
        "load",
        help="N episodes at once through the API: completion, status-read p99, peak RSS, log errors",
    )
    _load_flags(ld)
    _report_stack_flags(ld)
    ld.set_defaults(handler=_load, run_dir=Path(".geonav/bench/load-run"), data_dir=Path(".geonav/bench/load-data"))

    tr = bsub.add_parser("transport", help="512×512 frame over Zenoh vs HTTP (round trip, same payload)")
    tr.add_argument("--n", type=int, default=300)
    tr.add_argument("--json", dest="json_out", type=Path, default=None)
    tr.set_defaults(handler=_transport)

    mx = bsub.add_parser(
        "matrix",
        help="the generalisation matrix: every family × style × voice, GeoNav/greedy/random on test_unseen",
        description="Generates one world per combination and seed and runs the agents on each whole "
        "test_unseen split through the full stack, pooled per combination; rows are marked tuned / untuned / "
        "held-out. Finished worlds are kept under --out and skipped by a rerun.",
    )
    mx.add_argument("--seeds", default="61,67,71", help="comma list of world seeds (default: make bench's fresh seeds)")
    mx.add_argument("--blocks", type=int, default=2, help="blocks per world (default 2: one test_unseen block)")
    mx.add_argument(
        "--combos", default="default", help="'default' or comma list of family/style/voice, e.g. grid/summer/plain"
    )
    mx.add_argument("--agents", default="geonav,greedy,random", help="comma list of agents")
    mx.add_argument(
        "--per-difficulty",
        type=int,
        default=None,
        help="cap rows other than the headline ones to N episodes per difficulty (default: whole split)",
    )
    mx.add_argument("--out", type=Path, default=Path(".geonav/bench/matrix"), help="per-combination rows")
    mx.add_argument("--json", dest="json_out", type=Path, default=None, help="write the summary here")
    mx.add_argument(
        "--docs", type=Path, default=None, help="docs directory: write benchmarks/generalisation[-TAG].json, re-render"
    )
    mx.add_argument("--tag", default="", help="keep this run beside earlier ones as generalisation-TAG.json")
    mx.add_argument("--label", default="", help="what code was measured, for the report (default: the git commit)")
    _report_stack_flags(mx)
    mx.set_defaults(handler=_matrix)

    pg = bsub.add_parser(
        "pages",
        help="measure and render the per-service pages (docs/benchmarks/<page>.md beside <page>.json)",
        description="Each page runs its own measuring command, keeps the figures in <page>.json and renders "
        "<page>.md from that file alone. A page whose command fails keeps its last results.",
    )
    pg.add_argument("--pages", default="", help="comma list of pages (default: every page)")
    pg.add_argument("--docs", type=Path, default=Path("docs"), help="docs directory (default docs)")
    pg.add_argument("--quick", action="store_true", help="the tools' quick modes (numbers not for the report)")
    pg.add_argument("--rerender", action="store_true", help="re-render every page from its file, measure nothing")
    pg.set_defaults(handler=_pages)

    sc = bsub.add_parser(
        "scale",
        help="episodes/min with 1 and 2 orchestrator replicas on a throwaway PostgreSQL, and the hand-over time",
        description="One stack, the same episodes through one replica, one replica with twice the episodes in "
        "flight, two replicas, then two with one killed (-9) mid-run; writes DOCS/benchmarks/scale.json and "
        "re-renders DOCS/benchmarks.md from the results files.",
    )
    sc.add_argument(
        "--docs", type=Path, default=None, help="docs directory (default docs; .geonav/bench/quick with --quick)"
    )
    sc.add_argument(
        "--quick", action="store_true", help="6 episodes of 15 steps, a 5 s lease (a check, not the figures)"
    )
    sc.add_argument("--run-dir", type=Path, default=Path(".geonav/bench/scale-run"))  # scale.RUN_DIRS
    sc.add_argument("--data-dir", type=Path, default=Path(".geonav/bench/scale-data"))
    sc.set_defaults(handler=_scale)

    rd = bsub.add_parser(
        "readme",
        help="re-render docs/benchmarks.md and README's headline block from the results files (no benchmark run)",
    )
    rd.add_argument("--docs", type=Path, default=Path("docs"), help="docs directory (default docs)")
    rd.set_defaults(handler=_readme)

    for name, helptext in (
        ("perf", "the speed report (latency breakdown, transport, HSG scaling, throughput, memory)"),
        ("report", "the navigation report (the paper's tables on our worlds)"),
        ("all", "perf + report, written to docs/benchmarks.md (what `make bench` runs)"),
    ):
        p = bsub.add_parser(name, help=helptext)
        p.add_argument(
            "--quick", action="store_true", help="a minutes-long run for checks (numbers not for the report)"
        )
        p.add_argument(
            "--out", type=Path, default=None, help="docs directory (default docs; .geonav/bench/quick with --quick)"
        )
        p.add_argument(
            "--budget-s",
            type=float,
            default=None,
            help="wall seconds the planner may fill with optional sections (default 3600; with --quick the "
            "required sections only, unless a budget is given)",
        )
        _report_stack_flags(p)
        # 0: from the machine the planner measured (one worker per core, four episodes in flight per core)
        p.set_defaults(handler=_report, what=name, perception_workers=0, parallel=0)


def _world_source_flags(p: argparse.ArgumentParser, *, split: str, what: str) -> None:
    """A dataset directory or a seeded synthetic world (and its combination), and the split to use."""
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--world", type=Path, help="a dataset directory in the CityNav layout")
    src.add_argument("--seed", type=int, help="a synthetic world with this seed (generated when absent)")
    p.add_argument("--blocks", type=int, default=4, help="blocks of a generated world (default 4)")
    add_combination_args(p)
    p.add_argument(
        "--split",
        default=split,
        choices=("train", "val_seen", "val_unseen", "test_unseen", "all"),
        help=f"episodes to {what} (default {split})",
    )


def _report_stack_flags(p: argparse.ArgumentParser) -> None:
    """Like the nav flags, but on free ports by default: a running `geonav up` stays untouched."""
    p.add_argument("--perception-workers", type=int, default=2)
    p.add_argument("--parallel", type=int, default=8, help="episodes in parallel in the orchestrator")
    p.add_argument("--base-port", type=int, default=0, help="first of five HTTP ports (default: free ports)")
    p.add_argument("--zenoh", dest="endpoint", default="", help="router endpoint (default: a free port)")
    p.add_argument("--run-dir", type=Path, default=Path(".geonav/bench/run"))
    p.add_argument("--data-dir", type=Path, default=Path(".geonav/bench/data"))
    p.add_argument("--timeout", type=float, default=300.0)
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE")


def _stack_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--perception-workers", type=int, default=2)
    p.add_argument("--parallel", type=int, default=4, help="episodes in parallel in the orchestrator")
    p.add_argument("--base-port", type=int, default=8101)
    p.add_argument("--zenoh", dest="endpoint", default="tcp/127.0.0.1:7447")
    p.add_argument("--run-dir", type=Path, default=Path(".geonav/bench/run"))
    p.add_argument("--data-dir", type=Path, default=Path(".geonav/bench/data"))
    p.add_argument("--timeout", type=float, default=300.0)
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE")


def _load_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--episodes", type=int, default=50, help="episodes submitted at once (default 50)")
    p.add_argument("--max-steps", type=int, default=60, help="step limit of each episode (default 60)")
    p.add_argument("--readers", type=int, default=4, help="concurrent status readers (default 4)")
    p.add_argument("--seed", type=int, default=7, help="synthetic world seed (default 7)")
    p.add_argument("--blocks", type=int, default=4, help="blocks of the world (default 4)")
    p.add_argument("--quick", action="store_true", help="12 episodes of 15 steps (a check, not the figures)")
    p.add_argument("--json", dest="json_out", type=Path, default=None, help="write the result here")


def _scale(args: argparse.Namespace) -> int:
    from services.bench import pgcluster, report, scale, scale_doc

    if (why := pgcluster.unavailable_reason()) is not None:
        print(f"geonav bench scale: {why}", file=sys.stderr)
        return 2
    docs = args.docs or (report.QUICK_OUT if args.quick else Path("docs"))
    result = {"quick": args.quick, **scale.run(scale.QUICK if args.quick else scale.FULL, args.run_dir, args.data_dir)}
    scale_doc.save(docs, result)
    print(scale_doc.markdown(result))
    if (docs / report.RESULTS).exists():
        report.write(docs, {}, quick=False)  # a re-render: every other section keeps its numbers
    return 0


def _language(args: argparse.Namespace) -> int:
    from services.bench import language
    from services.bench.localize import default_parser

    texts = args.texts or language.REAL_TEXTS
    if texts.is_dir():
        texts = texts / language.REAL_TEXTS.name  # the realdata folder: its CityNav descriptions
    if not texts.is_file():
        if args.texts is None:
            print(f"geonav bench language: skipped, the real descriptions are not at {texts}")
            return 0
        print(f"geonav bench language: no descriptions file at {texts}", file=sys.stderr)
        return 2
    try:
        result = language.run_language(texts, args.labels or language.LABELS, default_parser(not args.no_semantic))
    except (ValueError, KeyError, OSError) as e:
        print(f"geonav bench language: {texts} or the labels cannot be read: {e}", file=sys.stderr)
        return 2
    print(result.markdown)
    if args.misses:
        for r in result.rows:
            if any(x["kind"] == args.misses and not x["carried"] for x in r.relations):
                print(f"{r.episode_id}: {r.chain}")
    outs = [args.json_out] if args.json_out else []
    if args.docs is not None:
        outs.append(args.docs / "benchmarks" / f"language-{args.tag}.json")
    _write_results(outs, result.summary, [r.row() for r in result.rows], meta=_language_meta(args))
    if args.docs is not None:
        from services.bench import language_doc

        print(f"rendered section 1c of {language_doc.write_section(args.docs)}", file=sys.stderr)
    return 0


def _write_results(
    paths: list[Path], summary: dict[str, Any], rows: list[dict[str, Any]], *, meta: dict[str, str] | None = None
) -> None:
    """A summary-and-rows results file (``--json``, a docs results file) at each path, folders made."""
    doc: dict[str, Any] = {"summary": summary, "rows": rows, **({"meta": meta} if meta is not None else {})}
    for out in paths:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(doc, indent=1))
        print(f"wrote {len(rows)} rows to {out}", file=sys.stderr)


def _language_meta(args: argparse.Namespace) -> dict[str, str]:
    from datetime import UTC, datetime

    command = "geonav bench language"
    if args.docs is not None:
        command += f" --docs {args.docs} --tag {args.tag}" + (f" --label {args.label!r}" if args.label else "")
    return {
        "command": command,
        "label": args.label or args.tag,
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }


def _paraphrase(args: argparse.Namespace) -> int:
    from services.bench.paraphrase import (
        PARAPHRASES,
        ParaphrasePlan,
        held_out_parts,
        run_paraphrase,
        world_held_out_parts,
    )
    from services.bench.worlds import ensure_world, world_dir
    from shared.schemas.vocab import Split

    if args.seed is not None and args.seed < 0:
        raise ConfigError("--seed must be ≥ 0")
    if not 1 <= args.blocks <= 64:
        raise ConfigError("--blocks must be between 1 and 64")
    if args.limit is not None and args.limit < 1:
        raise ConfigError("--limit must be ≥ 1")
    world = args.world
    if world is None:
        combo = combination_of(args)
        held = held_out_parts(combo.family, combo.style, combo.voice)
        if held:
            raise ConfigError(f"{', '.join(held)} is held out: the paraphrase suite never scores it")
        world = ensure_world(
            world_dir(args.seed, args.blocks, combo),
            args.seed,
            args.blocks,
            combo,
            lambda m: print(f"geonav bench paraphrase: {m}", file=sys.stderr),
        )
    elif not (world / "cityrefer").is_dir():
        raise ConfigError(f"{world} is not a dataset directory (no cityrefer/)")
    elif world_held_out_parts(world):
        raise ConfigError(f"{world} is a held-out world ({', '.join(world_held_out_parts(world))}): not scored")
    plan = ParaphrasePlan(
        world=world,
        split=None if args.split == "all" else Split(args.split),
        limit=args.limit,
        semantic=not args.no_semantic,
        paraphrases=args.paraphrases or PARAPHRASES,
    )
    result = run_paraphrase(plan)
    print(result.markdown)
    _write_results([args.json_out] if args.json_out else [], result.summary, [r.row() for r in result.rows])
    return 0


def _load(args: argparse.Namespace) -> int:
    from services.bench.load import cli_main

    return cli_main(args)


def _transport(args: argparse.Namespace) -> int:
    from services.bench.transport import run

    result = run(args.n)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json_out:
        args.json_out.write_text(text)
    return 0


def _localize(args: argparse.Namespace) -> int:
    from services.bench.localize import LocalizePlan, failures, run_localize
    from services.bench.worlds import ensure_world, world_dir
    from shared.schemas.vocab import Split

    if args.seed is not None and args.seed < 0:
        raise ConfigError("--seed must be ≥ 0")
    if not 1 <= args.blocks <= 64:
        raise ConfigError("--blocks must be between 1 and 64")
    if args.radius is not None and not 0 < args.radius <= 1000:
        raise ConfigError("--radius must be in (0, 1000] metres")
    if args.limit is not None and args.limit < 1:
        raise ConfigError("--limit must be ≥ 1")
    world = args.world
    if world is None:
        combo = combination_of(args)
        world = ensure_world(
            world_dir(args.seed, args.blocks, combo),
            args.seed,
            args.blocks,
            combo,
            lambda m: print(f"geonav bench localize: {m}", file=sys.stderr),
        )
    elif not (world / "cityrefer").is_dir():
        raise ConfigError(f"{world} is not a dataset directory (no cityrefer/)")
    plan = LocalizePlan(
        world=world,
        split=None if args.split == "all" else Split(args.split),
        radius_m=args.radius,
        limit=args.limit,
        semantic=not args.no_semantic,
    )
    result = run_localize(plan)
    print(result.markdown)
    for r in failures(result.rows, args.failures):
        print(f"\n{r.episode_id} [{r.template}] {r.instruction}\n  chain: {r.chain}\n  trace: {r.trace}")
    _write_results([args.json_out] if args.json_out else [], result.summary, [r.row() for r in result.rows])
    return 0


def _nav(args: argparse.Namespace) -> int:
    from services.bench.navbench import NavPlan, run_nav
    from services.bench.worlds import world_dir

    combo = combination_of(args)
    world = args.world
    if world is None:
        world = world_dir(args.seed, args.blocks, combo)
    elif not (world / "cityrefer").is_dir():
        raise ConfigError(f"{world} is not a dataset directory (no cityrefer/)")
    plan = NavPlan(
        world=world,
        seed=args.seed,
        blocks=args.blocks,
        combo=combo,
        split=args.split,
        difficulties=_csv(args.difficulty),
        per_difficulty=args.episodes,
        agents=_csv(args.agents),
        ablation_sets=[a.split("+") for a in _csv(args.ablations)],
        repeats=args.repeats,
        altitude=args.altitude,
    )
    result = run_nav(plan, args)
    print(result.markdown)
    if args.json_out:
        args.json_out.parent.mkdir(parents=True, exist_ok=True)
        args.json_out.write_text("".join(json.dumps(r) + "\n" for r in result.rows))
        print(f"wrote {len(result.rows)} rows to {args.json_out}", file=sys.stderr)
    return 0 if not result.failed else 1


def run_async(coro: Any) -> Any:
    return asyncio.run(coro)
