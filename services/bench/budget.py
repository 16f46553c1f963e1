"""The navigation report's cells: which runs each table row reads, at sizes the budget never touches.

A *variant* is what an episode request varies (agent, ablations, altitude, reasoner backend); a
*cell* is one table row's sample: a variant on a split, the whole split or — where a split holds
more than :data:`SAMPLE` episodes — a seeded sample of exactly :data:`SAMPLE`, spread over the
difficulties in proportion. A cell's size is fixed here because a smaller sample is a wider
interval, not a cheaper version of the same number: a slow machine loses whole *sections*
(:mod:`services.bench.planner`), never episodes.

Samples are nested — every cell of a split takes the same seeded episodes — so the plain GeoNav runs
of Table 1 on val_seen are also Table 3's "all modules" row and Table 5's 50 m row, and a run is
submitted once whatever the number of cells that read it. Repeats over sensor noise are their own
section (``noise``): repeat 0 is the table, repeats 1.. its noise spread.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from shared.schemas import Ablation, AgentKind, EpisodeRequest

SPLITS = ("test_unseen", "val_unseen", "val_seen")
DIFFICULTIES = ("easy", "medium", "hard")
ALTITUDES = (20.0, 50.0, 80.0, 100.0)
DEFAULT_ALTITUDE = 50.0
#: A cell is a whole split up to this many episodes, else a seeded sample of this many (issue 18).
SAMPLE = 150
#: Repeats of Table 1 on test_unseen when the ``noise`` section runs (repeat 0 plus two more).
NOISE_REPEATS = 3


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
AGENTS = (RANDOM, GREEDY, GEONAV)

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
    """Repeats ``first_repeat .. first_repeat + repeats - 1`` of a variant on a split's sample."""

    table: str  # "t1" | "t3" | "t5" (Table 2 reads Table 1's test_unseen cells)
    variant: Variant
    split: str
    repeats: int = 1
    first_repeat: int = 0


@dataclass(frozen=True)
class NavSection:
    """One optional (or required) part of the navigation report: the planner keeps or skips it whole."""

    name: str
    title: str
    required: bool
    specs: tuple[CellSpec, ...]


def sections(*, llm: bool = False, noise_repeats: int = NOISE_REPEATS) -> list[NavSection]:
    """The report's sections in the order the planner fills a budget (most telling first)."""
    test, vals = "test_unseen", ("val_unseen", "val_seen")
    noise = tuple(
        CellSpec("t1", v, test, (1 if v.deterministic else noise_repeats - 1), first_repeat=1)
        for v in AGENTS
        if noise_repeats > 1
    )
    out = [
        NavSection("t1_test", "Table 1 and 2 on test_unseen (one run per episode)", True,
                   tuple(CellSpec("t1", v, test) for v in AGENTS)),
        NavSection("t1_val", "Table 1 on val_unseen and val_seen", False,
                   tuple(CellSpec("t1", v, s) for s in vals for v in AGENTS)),
        NavSection("t3", "Table 3, module ablation on val_seen", False,
                   tuple(CellSpec("t3", v, "val_seen") for _, _, v in ABLATION_ROWS)),
        NavSection("t5", "Table 5, start altitude on val_seen", False,
                   tuple(CellSpec("t5", altitude_variant(a), "val_seen") for a in ALTITUDES)),
        NavSection("noise", f"sensor-noise repeats of Table 1 on test_unseen ({noise_repeats} runs per episode)",
                   False, noise),
    ]  # fmt: skip
    if llm:  # the LLM's latency makes it the dearest row: test_unseen only
        out.append(NavSection("llm", "GeoNav with the LLM reasoner on test_unseen", False,
                              (CellSpec("t1", GEONAV_LLM, test),)))  # fmt: skip
    return out


def sample(episodes: Mapping[tuple[str, str], Sequence[str]], seed: int = 0) -> dict[tuple[str, str], list[str]]:
    """A seeded shuffle of each (split, difficulty)'s episode ids: every cell of a split reads its head."""
    out = {}
    for key in sorted(episodes):
        ids = sorted(episodes[key])
        random.Random(f"{seed}:{key[0]}:{key[1]}").shuffle(ids)
        out[key] = ids
    return out


def quotas(counts: Mapping[str, int], size: int = SAMPLE) -> dict[str, int]:
    """Episodes per difficulty of a split's cell: all of them, or ``size`` shared in proportion
    (largest remainder, ties in difficulty order) so Table 2's rows keep the split's mix."""
    total = sum(counts.values())
    if total <= size:
        return dict(counts)
    exact = {d: size * n / total for d, n in counts.items()}
    out = {d: int(v) for d, v in exact.items()}
    for d in sorted(exact, key=lambda d: (-(exact[d] - out[d]), list(counts).index(d)))[: size - sum(out.values())]:
        out[d] += 1
    return out


def cell_episodes(cell: CellSpec, order: Mapping[tuple[str, str], Sequence[str]]) -> list[tuple[str, str]]:
    """(episode id, difficulty) of one cell: the head of each difficulty's shuffle, by its quota."""
    groups = {d: list(order.get((cell.split, d), [])) for d in DIFFICULTIES}
    q = quotas({d: len(g) for d, g in groups.items()})
    return [(e, d) for d in DIFFICULTIES for e in groups[d][: q[d]]]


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


def runs_of(specs: Iterable[CellSpec], order: Mapping[tuple[str, str], Sequence[str]]) -> list[PlannedRun]:
    """The de-duplicated runs, ordered repeat by repeat (the table's runs come back first)."""
    seen: dict[tuple[str, str, int], PlannedRun] = {}
    specs = list(specs)
    last = max((c.first_repeat + c.repeats for c in specs), default=0)
    for repeat in range(last):
        for c in specs:
            if not c.first_repeat <= repeat < c.first_repeat + c.repeats:
                continue
            for eid, diff in cell_episodes(c, order):
                run = PlannedRun(c.variant, eid, c.split, diff, repeat)
                seen.setdefault(run.key, run)
    return list(seen.values())


@dataclass(frozen=True)
class CostModel:
    """Seconds of stack time per run at the reference speed: ``per_episode + per_step × expected steps``.

    Calibrated on the 2-core machine with ``geonav bench all`` (2 perception workers, 8 episodes in
    parallel): 732 runs took 32,735 steps in 1,305 s (0.04 s per step with the per-episode work
    included). The planner multiplies by the machine's measured slowdown and divides by its cores
    beyond two; the expected steps per variant are that run's means.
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
    #: The runs' step limit: a mean above it is what a capped run (the quick report's) cannot reach.
    max_steps: int | None = None

    def run_s(self, variant: Variant) -> float:
        steps = self.steps.get(variant.label, self.steps["geonav"])
        if self.max_steps is not None:
            steps = min(steps, float(self.max_steps))
        extra = self.llm_extra_s if variant.reasoner_backend not in (None, "offline") else 0.0
        return self.per_episode_s + self.per_step_s * steps + extra


def section_work(
    section: NavSection, order: Mapping[tuple[str, str], Sequence[str]], model: CostModel
) -> dict[tuple[str, str, int], float]:
    """The section's runs by key with their reference cost (the planner counts a shared run once)."""
    return {r.key: model.run_s(r.variant) for r in runs_of(section.specs, order)}


def describe(specs: Sequence[CellSpec], order: Mapping[tuple[str, str], Sequence[str]]) -> list[dict[str, object]]:
    """One line per cell for the report: table, label, split, episodes, repeats."""
    return [
        {
            "table": c.table,
            "label": c.variant.label,
            "split": c.split,
            "episodes": len(cell_episodes(c, order)),
            "repeats": c.repeats,
            "first_repeat": c.first_repeat,
        }
        for c in specs
    ]
