"""``make bench``'s sections, priced for the planner: speed, navigation tables, matrix, pages.

Required: the speed report, Table 1 on test_unseen and the matrix's headline rows (the held-out
combination and the tuned reference on every fresh seed). Optional, in this order: Table 1 on the
validation splits, each other matrix combination (on every seed, or not at all), Tables 3 and 5,
the sensor-noise repeats, the orchestrator-replica scaling (``geonav bench scale``), the per-service pages.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from pathlib import Path

from services.bench import budget, pages
from services.bench.matrix import BENCH_SEEDS, EPISODES_PER_WORLD, default_combinations, fresh_seeds
from services.bench.navreport import NavSettings, counts_order, planned_sections
from services.bench.planner import Section
from services.simulator.synth.combos import HELD_OUT, Combination

#: Serial seconds of one matrix world: generation of a 2-block world and a stack start.
WORLD_FIXED_S = 25.0
PERF_S = {"full": 150.0, "quick": 45.0}
#: ``geonav bench scale``: a stack start, four passes over 12 (quick: 6) short episodes and the lease
#: run out once: 161 s on the 2-core machine at load 10-15 (docs/benchmarks.md, section 2b), serial.
SCALE_S = {"full": 160.0, "quick": 80.0}
MATRIX_AGENTS = (budget.GEONAV, budget.GREEDY, budget.RANDOM)


@dataclass(frozen=True)
class MatrixSettings:
    seeds: tuple[int, ...] = BENCH_SEEDS
    blocks: int = 2
    max_steps: int = 200
    difficulties: tuple[str, ...] = budget.DIFFICULTIES
    per_world: int = EPISODES_PER_WORLD
    agents: tuple[budget.Variant, ...] = MATRIX_AGENTS
    #: The rows that are required: the held-out combination and the tuned reference beside it.
    headline: tuple[Combination, ...] = (HELD_OUT, Combination())

    @property
    def agent_names(self) -> list[str]:
        return [v.label for v in self.agents]


FULL_MATRIX = MatrixSettings()
#: The machinery on one seed's held-out world, easy episodes, short runs, GeoNav alone: numbers not
#: for the report (greedy and random, and the tuned world's rendering, go through the same code in the
#: quick Table 1 and the full run), so that ``make bench-quick`` stays within its 3 minutes.
QUICK_MATRIX = MatrixSettings(
    seeds=BENCH_SEEDS[:1],
    max_steps=40,
    difficulties=("easy",),
    per_world=7,
    agents=(budget.GEONAV,),
    headline=(HELD_OUT,),
)


def matrix_section(name: str, title: str, required: bool, combos: Sequence[Combination], m: MatrixSettings) -> Section:
    model = budget.CostModel(max_steps=m.max_steps)
    per_episode = sum(model.run_s(v) for v in m.agents)
    work: dict[Hashable, float] = {(c.label, seed): m.per_world * per_episode for c in combos for seed in m.seeds}
    return Section(name, title, required, work, WORLD_FIXED_S * len(work))


def sections(nav: NavSettings, nav_world: Path, m: MatrixSettings, *, quick: bool, llm: bool = False) -> list[Section]:
    """Every section of the report with its price; refuses a seed the tuning ledger lists."""
    others = [c for c in default_combinations() if c not in m.headline]
    fresh_seeds(m.seeds, [*m.headline, *others])
    order = counts_order(nav_world, nav.difficulties)
    model = budget.CostModel(max_steps=nav.max_steps)
    navs = {s.name: s for s in planned_sections(nav, llm=llm)}

    def nav_section(name: str) -> Section:
        s = navs[name]
        work: dict[Hashable, float] = {k: v for k, v in budget.section_work(s, order, model).items()}
        return Section(s.name, s.title, s.required, work)

    out = [
        Section("perf", "the speed report (section 2)", True, fixed_s=PERF_S["quick" if quick else "full"]),
        nav_section("t1_test"),
        matrix_section("headline", "matrix headline rows (held-out and tuned reference)", True, m.headline, m),
        nav_section("t1_val"),
    ]
    out += [matrix_section(f"matrix {c.label}", f"matrix row {c.label}", False, [c], m) for c in others]
    out += [nav_section(n) for n in ("t3", "t5", "noise", *(["llm"] if llm else []))]
    out.append(
        Section(
            "scale",
            "orchestrator replicas, 1 vs 2, and the hand-over",
            False,
            fixed_s=SCALE_S["quick" if quick else "full"],
        )
    )
    page_cost = sum(p.cost_s for p in pages.PAGES) * (0.2 if quick else 1.0)
    out.append(Section("pages", "the per-service pages (docs/benchmarks/*.md)", False, fixed_s=page_cost))
    return out


def matrix_combos(kept: Sequence[str], m: MatrixSettings = FULL_MATRIX) -> list[Combination]:
    """The matrix rows the schedule kept: the headline ones, then the others in the default order."""
    rows = list(m.headline)
    rows += [c for c in default_combinations() if c not in m.headline and f"matrix {c.label}" in kept]
    return rows
