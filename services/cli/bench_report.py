"""Handlers of the report side of ``geonav bench``: the matrix, the per-service pages, the README's
headline and ``perf | report | all``; the flags are registered with the rest in :mod:`services.cli.bench`.

Apart from the single-measurement handlers because these write documents: each renders what a
results file holds, and a failure of one part is recorded beside the others' results.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from shared.errors import ConfigError


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def matrix(args: argparse.Namespace) -> int:
    from services.bench.matrix import MatrixPlan, default_combinations, run_matrix
    from services.bench.matrix_doc import RESULTS, markdown
    from services.simulator.synth.combos import Combination

    try:
        seeds = tuple(int(v) for v in _csv(args.seeds))
    except ValueError:
        raise ConfigError("--seeds must be a comma list of integers") from None
    if not seeds or any(v < 0 for v in seeds):
        raise ConfigError("--seeds must name at least one seed, each ≥ 0")
    if not 2 <= args.blocks <= 64:
        raise ConfigError("--blocks must be between 2 and 64 (one block has no unseen split)")
    if args.combos == "default":
        combos = default_combinations()
    else:
        combos = []
        for item in _csv(args.combos):
            parts = item.split("/")
            if len(parts) != 3:
                raise ConfigError(f"--combos item {item!r} is not family/style/voice")
            combos.append(Combination(*parts).validated())
    if args.per_difficulty is not None and args.per_difficulty < 1:
        raise ConfigError("--per-difficulty must be ≥ 1")
    plan = MatrixPlan(
        seeds=seeds,
        blocks=args.blocks,
        combos=combos,
        agents=_csv(args.agents),
        out=args.out,
        per_difficulty=args.per_difficulty,
    )
    result = run_matrix(plan, args)
    result["command"] = "geonav bench matrix " + " ".join(sys.argv[3:]) if len(sys.argv) > 3 else "geonav bench matrix"
    result["label"] = args.label or _git_commit()
    print(markdown(result))
    if args.json_out is not None:
        args.json_out.parent.mkdir(parents=True, exist_ok=True)
        args.json_out.write_text(json.dumps(result, indent=1))
    if args.docs is not None:
        from services.bench import report

        target = args.docs / (RESULTS.replace(".json", f"-{args.tag}.json") if args.tag else RESULTS)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(json.dumps(result, indent=1) + "\n")
        report.write(args.docs, {}, quick=False)
    return 0


def _git_commit() -> str:
    import subprocess

    r = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False)
    return f"commit {r.stdout.strip()}" if r.returncode == 0 and r.stdout.strip() else "unknown commit"


def pages(args: argparse.Namespace) -> int:
    from services.bench import pages

    known = [p.name for p in pages.PAGES]
    wanted = _csv(args.pages) or known
    unknown = sorted(set(wanted) - set(known))
    if unknown:
        raise ConfigError(f"--pages: unknown page(s) {', '.join(unknown)} (known: {', '.join(known)})")
    if args.rerender:
        pages.rerender(args.docs)
        return 0
    status = pages.run(args.docs, wanted, quick=args.quick)
    for name, state in status.items():
        print(f"bench pages: {name} {state}", file=sys.stderr)
    return 1 if "failed" in status.values() else 0


def readme(args: argparse.Namespace) -> int:
    from services.bench import readme, report

    if not (args.docs / report.RESULTS).exists():
        raise ConfigError(f"{args.docs / report.RESULTS} does not exist (run make bench first)")
    report.write(args.docs, {}, quick=False)
    if not readme.update(args.docs):
        raise ConfigError(f"{readme.README} has no headline markers")
    return 0


def report(args: argparse.Namespace) -> int:
    from services.bench import report

    if args.budget_s is not None and not 10.0 <= args.budget_s <= 86_400.0:
        raise ConfigError("--budget-s must be between 10 and 86400")
    if not 0 <= args.parallel <= 64:
        raise ConfigError("--parallel must be between 0 (from the machine) and 64")
    started = time.monotonic()
    path, failed = report.run_all(args)
    print(f"bench {args.what}: {path} in {(time.monotonic() - started) / 60:.1f} min", file=sys.stderr)
    for name, why in failed.items():
        print(f"bench {args.what}: section {name} failed: {why}", file=sys.stderr)
    return 1 if failed else 0
