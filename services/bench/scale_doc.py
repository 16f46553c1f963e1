"""The scaling section of ``docs/benchmarks.md``, from its results file alone (no benchmark machinery imported)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from services.bench.docfmt import num, table

RESULTS = "benchmarks/scale.json"
COMMAND = "geonav bench scale"


def save(out_dir: Path, result: dict[str, Any]) -> Path:
    """Write the results file (keys sorted, so a re-run diffs cleanly); its path."""
    path = out_dir / RESULTS
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    return path


def load(out_dir: Path) -> dict[str, Any] | None:
    """The results file, or None when it is missing or not a JSON object."""
    try:
        data = json.loads((out_dir / RESULTS).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def markdown(r: dict[str, Any]) -> str:
    s = r.get("settings") or {}
    m = r.get("machine") or {}
    h = r.get("handover") or {}
    quick = " **Quick settings** (`--quick`): a check of the machinery, not the report's figures." * bool(
        r.get("quick")
    )
    rows = [
        [
            str(t.get("config")),
            str(t.get("in_flight", "?")),
            f"{t.get('finished')}/{t.get('episodes')}",
            num(t.get("wall_s")),
            num(t.get("episodes_per_min"), 2),
            "–" if "same_as_1_replica" not in t else f"{t['same_as_1_replica']}/{t.get('episodes')}",
        ]
        for t in r.get("throughput") or []
    ]
    steps = ", ".join(num(x, 1) for x in h.get("first_step_after_kill_s") or []) or "–"
    lines = [
        f"Measured by `{COMMAND}` (`services/bench/scale.py`) on {m.get('date', '?')}: {m.get('cpu', '?')}, "
        f"load average {_load(r.get('load_before'))} before and {_load(r.get('load_after'))} after "
        f"(the machine is shared), {num(r.get('wall_s'), 0)} s in all.{quick}",
        "",
        f"One stack (one simulator, memory, perception and reasoner; {s.get('workers')} perception workers) on "
        f"a throwaway PostgreSQL; the same {s.get('episodes')} episodes ({r.get('world', '?')}, at most "
        f"{s.get('max_steps')} steps, seed 5) through one orchestrator replica, one replica with twice the "
        "episodes in flight (the control: a second replica doubles them too), then two replicas, each running "
        f"{s.get('parallel')} at once. *Same results* counts the episodes whose outcome, steps and final "
        "distance equal the first run's.",
        "",
        table(["orchestrators", "in flight", "finished", "wall s", "episodes/min", "same results"], rows),
        "",
        f"Two replicas over one: **{num(r.get('speedup_2_over_1'), 2)}×** episodes/min; over one replica with "
        f"as many episodes in flight: **{num(r.get('speedup_2_over_1_wide'), 2)}×**. The first ratio is mostly "
        "the doubled episodes in flight (which one replica also gets from `GEONAV_ORCHESTRATOR_PARALLEL_EPISODES`); "
        "the second is what a second orchestrator process adds by itself (1.00× would be nothing) while memory, "
        "the simulator and perception are one replica each on the same cores.",
        "",
        "**Hand-over after `kill -9`** of one replica while it runs episodes (no lease handed back), lease "
        f"{num(s.get('lease_s'), 0)} s (`GEONAV_ORCHESTRATOR_LEASE_S`), claim poll {num(s.get('claim_poll_s'), 1)} s:",
        "",
        table(
            ["figure", "value"],
            [
                ["episodes it held, taken over", f"{h.get('taken_over')} of {h.get('episodes')} submitted"],
                ["kill → first step of each taken-over episode on the survivor (s)", steps],
                ["**hand-over time** (kill → the last one's first step)", f"**{num(h.get('handover_s'))} s**"],
                ["kill → every episode of the phase done (s)", num(h.get("all_done_after_kill_s"))],
                ["finished, results equal to one replica's", f"{h.get('finished')}, {h.get('same_as_1_replica')}"],
            ],
        ),
        *_no_step(h),
        "",
        "The hand-over is the lease running out (between two thirds of it and all of it after the kill: it is "
        "renewed every third), the next claim poll, a free slot on the survivor (it runs "
        f"{s.get('parallel')} at once) and the episode's start; a replica restarted under the same owner name (a "
        "StatefulSet pod) renews first and takes its episodes back at once instead (docs/reliability.md).",
    ]
    return "\n".join(lines)


def _no_step(h: dict[str, Any]) -> list[str]:
    """Taken-over episodes that ended without stepping again: named, since they have no hand-over time."""
    failed = h.get("ended_without_a_step") or {}
    if not failed:
        return []
    return [
        "",
        f"**{len(failed)} taken-over episode(s) ended without a step** on the survivor (no hand-over time):",
        "",
    ] + [f"- `{eid}`: {why}" for eid, why in sorted(failed.items())]


def _load(v: Any) -> str:
    return "?" if not v else " / ".join(num(x, 1) for x in v)


def section(out_dir: Path) -> str:
    r = load(out_dir)
    if r is None:
        return f"(not measured yet: `{COMMAND}`)"
    return markdown(r)
