"""The bench's planner: measure the machine first, then choose how — never how much — to run.

Sample sizes are fixed by the report (:mod:`services.bench.budget`: a whole split or 150 seeded
episodes per cell; every seed of the matrix). What a time budget may change is the wall time: the
perception workers and episodes in flight (from the cores), and which *optional sections* run. A
section is kept or skipped whole, in priority order, and the report names every skipped one with
its estimate, so a slow day gives fewer tables, never thinner ones.

The machine's speed is one number, the *slowdown*: the seconds a fixed CPU workload (the kind of
image work perception does, plus Python bookkeeping) takes here, over the seconds it took on the
machine the cost model was calibrated on. The clock is injected so the planner is tested without
waiting.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

#: The cost model's machine: 2 cores, where :func:`reference_work` took this long (median of 3).
REFERENCE_CORES = 2
REFERENCE_WORK_S = 0.9
#: ``make bench``'s wall-time budget on the 2-core machine (issue 18).
DEFAULT_BUDGET_S = 3600.0


def reference_work() -> int:
    """About a second of perception-like work on the reference machine (colour conversion, blur, edges,
    components on a 512² frame) and interpreter bookkeeping; deterministic, no I/O."""
    import cv2
    import numpy as np

    img = np.random.default_rng(0).integers(0, 255, (512, 512, 3), dtype=np.uint8)
    acc = 0
    for _ in range(60):
        hsv = cv2.GaussianBlur(cv2.cvtColor(img, cv2.COLOR_BGR2HSV), (5, 5), 0)
        n, _labels = cv2.connectedComponents(cv2.Canny(hsv[:, :, 2], 50, 150))
        acc += int(n) + sum(x % 7 for x in range(4000))
    return acc


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class Machine:
    """How much slower than the reference this machine is, and how many cores it has."""

    slowdown: float
    cores: int

    @property
    def workers(self) -> int:
        """Perception workers: one per core (at least the reference's two, at most eight)."""
        return max(REFERENCE_CORES, min(8, self.cores))

    @property
    def parallel(self) -> int:
        """Episodes in flight: four per core, as calibrated (8 on two cores), at most 32."""
        return max(8, min(32, 4 * self.cores))

    def wall_s(self, work_s: float, fixed_s: float = 0.0) -> float:
        """Wall time of ``work_s`` reference seconds of parallel stack work plus ``fixed_s`` serial
        (stack starts, world generation): cores beyond the reference's share the parallel part."""
        return self.slowdown * (work_s * REFERENCE_CORES / max(REFERENCE_CORES, self.cores) + fixed_s)


def measure(
    clock: Callable[[], float] = time.perf_counter,
    work: Callable[[], object] = reference_work,
    *,
    cores: int | None = None,
    repeats: int = 3,
) -> Machine:
    """Time :func:`reference_work` ``repeats`` times (the median: a shared machine has bursts)."""
    times = []
    for _ in range(repeats):
        start = clock()
        work()
        times.append(clock() - start)
    slowdown = max(0.25, statistics.median(times) / REFERENCE_WORK_S)
    return Machine(round(slowdown, 3), cores if cores is not None else usable_cores())


@dataclass(frozen=True)
class Section:
    """A part of the report, kept or skipped whole.

    ``work`` maps each unit of work (a run, a world's episodes) to its reference seconds; two
    sections that share a unit (Table 3's plain GeoNav row is Table 1's val_seen run) pay for it
    once, in the first that is kept. ``fixed_s`` is serial time (stack starts, generation).
    """

    name: str
    title: str
    required: bool
    work: Mapping[Hashable, float] = field(default_factory=dict)
    fixed_s: float = 0.0


@dataclass(frozen=True)
class Schedule:
    machine: Machine
    budget_s: float
    kept: tuple[str, ...]
    skipped: tuple[tuple[str, str, float], ...]  # (name, title, estimated wall s had it run)
    estimates: Mapping[str, float]  # wall s of each kept section
    estimate_s: float
    #: Each re-plan of the run so far: after which sections, at what measured slowdown, what it dropped.
    replans: tuple[Mapping[str, Any], ...] = ()

    def runs(self, name: str) -> bool:
        return name in self.kept

    def describe(self) -> dict[str, Any]:
        """The plan as the results file keeps it (the report prints it)."""
        return {
            "slowdown": self.machine.slowdown,
            "cores": self.machine.cores,
            "workers": self.machine.workers,
            "parallel": self.machine.parallel,
            "budget_s": self.budget_s,
            "estimate_s": round(self.estimate_s, 1),
            "kept": [{"name": n, "estimate_s": round(self.estimates[n], 1)} for n in self.kept],
            "skipped": [{"name": n, "title": t, "estimate_s": round(s, 1)} for n, t, s in self.skipped],
            "replans": [dict(r) for r in self.replans],
        }


def schedule(
    sections: Sequence[Section], budget_s: float, machine: Machine, paid_already: Iterable[Hashable] = ()
) -> Schedule:
    """Required sections always run (over budget if they must: their samples are not negotiable);
    each optional one, in the given order, runs when it still fits beside everything kept so far."""
    paid: set[Hashable] = set(paid_already)
    kept: list[str] = []
    estimates: dict[str, float] = {}
    skipped: list[tuple[str, str, float]] = []
    total = 0.0

    def cost(s: Section) -> float:
        return machine.wall_s(sum(v for k, v in s.work.items() if k not in paid), s.fixed_s)

    for s in [s for s in sections if s.required] + [s for s in sections if not s.required]:
        wall = cost(s)
        if s.required or total + wall <= budget_s:
            kept.append(s.name)
            estimates[s.name] = wall
            total += wall
            paid.update(s.work)
        else:
            skipped.append((s.name, s.title, wall))
    order = [s.name for s in sections]
    kept.sort(key=order.index)
    return Schedule(machine, budget_s, tuple(kept), tuple(skipped), estimates, total)


def observed_slowdown(plan: Schedule, ran: Iterable[str], wall_s: float) -> float:
    """The slowdown the run itself showed: ``wall_s`` over the reference-speed estimate of what ran."""
    reference_s = sum(plan.estimates.get(n, 0.0) for n in ran) / plan.machine.slowdown
    return max(0.25, wall_s / reference_s) if reference_s > 0 else plan.machine.slowdown


def replan(
    plan: Schedule, sections: Sequence[Section], done: Iterable[str], spent_s: float, slowdown: float
) -> Schedule:
    """Re-price the kept sections not yet run at the slowdown the run has shown, in the budget left.

    A shared machine's load changes within an hour: a plan made on a quiet minute would overrun by
    the whole difference. Sections already run stay; required ones still run; an optional one is
    dropped whole when it no longer fits, and the re-plan is recorded with what it dropped.
    """
    finished = set(done)
    by_name = {s.name: s for s in sections}
    paid = {k for n in finished if n in by_name for k in by_name[n].work}
    waiting = [s for s in sections if s.name in plan.kept and s.name not in finished]
    machine = replace(plan.machine, slowdown=round(max(0.25, slowdown), 3))
    rest = schedule(waiting, max(0.0, plan.budget_s - spent_s), machine, paid)
    kept = [n for n in plan.kept if n in finished or n in rest.kept]
    estimates = {**{n: plan.estimates[n] for n in kept if n in finished}, **rest.estimates}
    note: dict[str, Any] = {"after": sorted(finished), "spent_s": round(spent_s, 1), "was": plan.machine.slowdown}
    note["slowdown"] = machine.slowdown
    note["dropped"] = [n for n, _, _ in rest.skipped]
    return Schedule(
        machine,
        plan.budget_s,
        tuple(kept),
        plan.skipped + rest.skipped,
        estimates,
        spent_s + rest.estimate_s,
        (*plan.replans, note),
    )


def only(names: Iterable[str], sections: Sequence[Section]) -> list[Section]:
    """The sections named, required or not (``--sections``): a partial re-run of the report."""
    wanted = set(names)
    return [s for s in sections if s.name in wanted]
