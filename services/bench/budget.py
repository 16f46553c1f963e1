"""The navigation report's plan: which cells, how many episodes × repeats each, sized to a time budget.

A *variant* is what an episode request varies (agent, ablations, altitude, reasoner backend); a
*cell* is one table row's sample: a variant on a split, ``per_difficulty`` episodes of each
difficulty, ``repeats`` seeds. Samples are nested — every cell of a split takes a prefix of the same
seeded shuffle of that split's episodes — so the plain GeoNav runs of Table 1 on val_seen are also
Table 3's "all modules" row and Table 5's 50 m row: a run is submitted once, whatever the number of
cells that read it.

The planner grows the samples one episode per difficulty at a time, Table 1 on test_unseen first and
most often, while the estimate fits the budget under a cost model of seconds per run (per expected
step, plus a fixed cost per episode) measured on the stack. The plan depends only on its inputs, so
a re-run asks for exactly the same episodes and seeds.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

from shared.schemas import Ablation, AgentKind, EpisodeRequest

SPLITS = ("test_unseen", "val_unseen", "val_seen")
DIFFICULTIES = ("easy", "medium", "hard")
ALTITUDES = (20.0, 50.0, 80.0, 100.0)
DEFAULT_ALTITUDE = 50.0


@dataclass(frozen=True, order=True)
class Variant:
    """What one episode request varies; ``label`` names it in tables and in the JSONL."""

    label: str
    agent: AgentKind = AgentKind.GEONAV
    ablations: tuple[Ablation, ...] = ()
    altitude_m: float | None = None  # None: the simulator's default start altitude (50 m)
    reasoner_backend: str | None = None

    def request(self, dataset_episode: str, seed: int, max_steps: int) -> EpisodeRequest:
        return EpisodeRequest(
            dataset_episode=dataset_episode,
            agent=self.agent,
            ablations=list(self.ablations),
            seed=seed,
            altitude_m=self.altitude_m,
            max_steps=max_steps,
            reasoner_backend=self.reasoner_backend,
        )

    @property
    def deterministic(self) -> bool:
        """Greedy ignores the camera and the seed: its repeats are identical by construction."""
        return self.agent is AgentKind.GREEDY


RANDOM = Variant("random", AgentKind.RANDOM)
GREEDY = Variant("greedy", AgentKind.GREEDY)
GEONAV = Variant("geonav")
GEONAV_LLM = Variant("geonav llm", reasoner_backend="llm")

#: Table 3's rows, in the paper's order: (row name, the modules that are on, the variant).
ABLATION_ROWS: tuple[tuple[str, str, Variant], ...] = (
    ("SCM", "SCM", Variant("geonav no_hsg no_mns", ablations=(Ablation.NO_HSG, Ablation.NO_MNS))),
    ("SCM+HSG", "SCM, HSG", Variant("geonav no_mns", ablations=(Ablation.NO_MNS,))),
    ("SCM+MNS", "SCM, MNS", Variant("geonav no_hsg", ablations=(Ablation.NO_HSG,))),
    ("HSG+MNS", "HSG, MNS", Variant("geonav no_scm", ablations=(Ablation.NO_SCM,))),
    ("SCM+HSG+MNS", "SCM, HSG, MNS", GEONAV),
)


def altitude_variant(altitude: float) -> Variant:
    if altitude == DEFAULT_ALTITUDE:
        return GEONAV  # the default altitude is Table 1's GeoNav run
    return Variant(f"geonav {altitude:g}m", altitude_m=altitude)


@dataclass(frozen=True)
class CellSpec:
    table: str  # "t1" | "t3" | "t5" (Table 2 reads Table 1's test_unseen cells)
    variant: Variant
    split: str
    per_difficulty: int
    repeats: int


@dataclass(frozen=True)
class Sizes:
    """Episodes per difficulty for each group of cells, and the repeats.

    Table 1 on test_unseen (the headline, and Table 2) gets ``repeats``; the other cells get
    ``other_repeats``, because on a 2-core machine the budget buys either repeats or episodes, and
    beyond a few repeats of the same episodes (which differ only in sensor noise) episodes tell more.
    """

    t1_test: int
    t1_val: int
    t3: int
    t5: int
    repeats: int = 5
    other_repeats: int = 2
    deterministic_repeats: int = 2  # greedy: 2 repeats show in the run that the std is 0


@dataclass(frozen=True)
class CostModel:
    """Seconds of stack time per run: ``per_episode + per_step × expected steps``.

    Calibrated on the 2-core machine with ``geonav bench all`` (2 perception workers, 8 episodes in
    parallel): after the perception and memory speed-ups, 510 runs took 18,140 steps in 678 s
    (0.037 s per step with the per-episode work included; 0.13 s before them). The figures below keep
    about a tenth of margin for a machine shared with other work; a slower machine takes longer, up
    to budget × grace (1.4), and only past that loses repeats (the runner cancels what is still
    queued), never the report. The expected
    steps per variant are that run's means.
    """

    per_episode_s: float = 0.2
    per_step_s: float = 0.04
    steps: Mapping[str, float] = field(
        default_factory=lambda: {
            "random": 9.3,
            "greedy": 28.8,
            "geonav": 57.1,
            "geonav llm": 57.1,
            "geonav no_hsg no_mns": 24.6,
            "geonav no_mns": 26.8,
            "geonav no_hsg": 56.3,
            "geonav no_scm": 64.4,
            "geonav 20m": 89.8,
            "geonav 80m": 35.8,
            "geonav 100m": 31.8,
        }
    )
    llm_extra_s: float = 20.0  # LLM latency per run (10 calls of ~2 s), on top of the stack's work

    def run_s(self, variant: Variant) -> float:
        steps = self.steps.get(variant.label, self.steps["geonav"])
        extra = self.llm_extra_s if variant.reasoner_backend not in (None, "offline") else 0.0
        return self.per_episode_s + self.per_step_s * steps + extra


def cells(sizes: Sizes, *, llm: bool = False) -> list[CellSpec]:
    """Every table row's sample (Table 2 reuses Table 1's test_unseen cells)."""
    out: list[CellSpec] = []
    for split in SPLITS:
        test = split == "test_unseen"
        n, repeats = (sizes.t1_test, sizes.repeats) if test else (sizes.t1_val, sizes.other_repeats)
        for v in (RANDOM, GREEDY, GEONAV):
            out.append(CellSpec("t1", v, split, n, _repeats(v, repeats, sizes)))
        if llm and test:  # the LLM's latency makes it the dearest row: test_unseen only, fewer repeats
            out.append(CellSpec("t1", GEONAV_LLM, split, n, sizes.other_repeats))
    for _, _, v in ABLATION_ROWS:
        out.append(CellSpec("t3", v, "val_seen", sizes.t3, sizes.other_repeats))
    for alt in ALTITUDES:
        out.append(CellSpec("t5", altitude_variant(alt), "val_seen", sizes.t5, sizes.other_repeats))
    return out


def _repeats(v: Variant, repeats: int, sizes: Sizes) -> int:
    return min(repeats, sizes.deterministic_repeats) if v.deterministic else repeats


def sample(episodes: Mapping[tuple[str, str], Sequence[str]], seed: int = 0) -> dict[tuple[str, str], list[str]]:
    """A seeded shuffle of each (split, difficulty)'s episode ids: cells take prefixes of it."""
    out = {}
    for key in sorted(episodes):
        ids = sorted(episodes[key])
        random.Random(f"{seed}:{key[0]}:{key[1]}").shuffle(ids)
        out[key] = ids
    return out


@dataclass(frozen=True)
class PlannedRun:
    variant: Variant
    dataset_episode: str
    split: str
    difficulty: str
    repeat: int

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.variant.label, self.dataset_episode, self.repeat)


def cell_episodes(cell: CellSpec, order: Mapping[tuple[str, str], Sequence[str]]) -> list[tuple[str, str]]:
    """(episode id, difficulty) of one cell: a prefix of each difficulty's shuffle."""
    out = []
    for d in DIFFICULTIES:
        out += [(e, d) for e in list(order.get((cell.split, d), []))[: cell.per_difficulty]]
    return out


def runs_of(specs: Iterable[CellSpec], order: Mapping[tuple[str, str], Sequence[str]]) -> list[PlannedRun]:
    """The de-duplicated runs, ordered repeat by repeat (a deadline then costs repeats, not cells)."""
    seen: dict[tuple[str, str, int], PlannedRun] = {}
    specs = list(specs)
    for repeat in range(max((c.repeats for c in specs), default=0)):
        for c in specs:
            if repeat >= c.repeats:
                continue
            for eid, diff in cell_episodes(c, order):
                run = PlannedRun(c.variant, eid, c.split, diff, repeat)
                seen.setdefault(run.key, run)
    return list(seen.values())


def cost_s(runs: Iterable[PlannedRun], model: CostModel) -> float:
    return sum(model.run_s(r.variant) for r in runs)


#: The order in which the planner grows the samples, one episode per difficulty at a time: Table 1 on
#: test_unseen (the headline, and Table 2) four times as often as each of the other groups.
GROWTH = ("t1_test", "t1_test", "t1_test", "t1_test", "t3", "t5", "t1_val")
CAPS = {"t1_test": "test_unseen", "t1_val": "val", "t3": "val_seen", "t5": "val_seen"}


@dataclass(frozen=True)
class Plan:
    sizes: Sizes
    specs: list[CellSpec]
    runs: list[PlannedRun]
    estimate_s: float
    budget_s: float
    order: Mapping[tuple[str, str], Sequence[str]]


def plan(
    order: Mapping[tuple[str, str], Sequence[str]],
    budget_s: float,
    *,
    repeats: int = 5,
    other_repeats: int = 2,
    model: CostModel | None = None,
    llm: bool = False,
) -> Plan:
    """The plan grown from one episode per difficulty everywhere while its estimate fits ``budget_s``.

    Growth follows :data:`GROWTH` round-robin; a group that would overrun the budget, or has no
    episodes left, stops growing while the others go on. The smallest plan is returned even when it
    does not fit, so a tiny budget still gives every table a row (its estimate says by how much it
    is over). Same inputs, same plan.
    """
    model = model or CostModel()
    available = _available(order)

    def build(sizes: Sizes) -> Plan:
        specs = cells(sizes, llm=llm)
        runs = runs_of(specs, order)
        return Plan(sizes, specs, runs, cost_s(runs, model), budget_s, order)

    best = build(Sizes(1, 1, 1, 1, repeats=repeats, other_repeats=other_repeats))
    open_groups = set(GROWTH)
    while open_groups:
        for group in GROWTH:
            if group not in open_groups:
                continue
            n = getattr(best.sizes, group) + 1
            candidate = build(replace(best.sizes, **{group: n})) if n <= available[CAPS[group]] else None
            if candidate is None or candidate.estimate_s > budget_s:
                open_groups.discard(group)
            else:
                best = candidate
    return best


def _available(order: Mapping[tuple[str, str], Sequence[str]]) -> dict[str, int]:
    """Per group of cells, the fewest episodes of any (split, difficulty) the sample has."""

    def least(splits: Sequence[str]) -> int:
        counts = [len(order[(s, d)]) for s in splits for d in DIFFICULTIES if order.get((s, d))]
        return min(counts) if counts else 0

    return {
        "test_unseen": least(["test_unseen"]),
        "val": least(["val_unseen", "val_seen"]),
        "val_seen": least(["val_seen"]),
    }


def describe(p: Plan) -> list[dict[str, object]]:
    """One line per cell for the report: table, label, split, episodes × repeats."""
    return [
        {
            "table": c.table,
            "label": c.variant.label,
            "split": c.split,
            "episodes": len(cell_episodes(c, p.order)),
            "per_difficulty": c.per_difficulty,
            "repeats": c.repeats,
        }
        for c in p.specs
    ]
