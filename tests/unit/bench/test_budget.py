"""The navigation report's planner: nested samples, shared runs, repeat-major order, the budget."""

from __future__ import annotations

from services.bench import budget
from services.bench.budget import GEONAV, CostModel, Sizes, cells, plan, runs_of, sample
from shared.schemas import AgentKind


def fake_order(n: int = 20) -> dict[tuple[str, str], list[str]]:
    episodes = {
        (split, d): [f"map_{split}:{d}{i}:0" for i in range(n)] for split in budget.SPLITS for d in budget.DIFFICULTIES
    }
    return sample(episodes, seed=0)


def test_sample_is_a_deterministic_shuffle_of_each_group() -> None:
    raw = {("val_seen", "easy"): [f"e{i}" for i in range(10)]}
    a, b = sample(raw, seed=3), sample(raw, seed=3)
    assert a == b
    assert sorted(a[("val_seen", "easy")]) == sorted(raw[("val_seen", "easy")])
    assert sample(raw, seed=4) != a


def test_cells_cover_the_papers_tables() -> None:
    specs = cells(Sizes(t1_test=2, t1_val=1, t3=1, t5=1))
    tables = {(c.table, c.split) for c in specs}
    assert ("t1", "test_unseen") in tables and ("t1", "val_seen") in tables and ("t1", "val_unseen") in tables
    assert [c.variant.label for c in specs if c.table == "t3"] == [v.label for _, _, v in budget.ABLATION_ROWS]
    assert [c.variant.altitude_m for c in specs if c.table == "t5"] == [20.0, None, 80.0, 100.0]
    greedy = next(c for c in specs if c.variant.agent is AgentKind.GREEDY)
    assert greedy.repeats == 2  # deterministic: two repeats show the std is 0
    assert not any(c.variant.reasoner_backend for c in specs)
    llm = [c for c in cells(Sizes(1, 1, 1, 1), llm=True) if c.variant.reasoner_backend == "llm"]
    assert [(c.split, c.repeats) for c in llm] == [("test_unseen", 2)]


def test_shared_runs_are_submitted_once_and_nested() -> None:
    order = fake_order()
    specs = cells(Sizes(t1_test=3, t1_val=4, t3=2, t5=1, repeats=3, other_repeats=2))
    runs = runs_of(specs, order)
    keys = [r.key for r in runs]
    assert len(keys) == len(set(keys))
    geonav_val_seen = [r for r in runs if r.variant == GEONAV and r.split == "val_seen"]
    # Table 1's val_seen GeoNav cell (4 per difficulty) contains Tables 3/5's (2 and 1 per difficulty)
    assert len(geonav_val_seen) == 4 * 3 * 2
    test_geonav = [r for r in runs if r.variant == GEONAV and r.split == "test_unseen"]
    assert len(test_geonav) == 3 * 3 * 3  # Table 1 on test_unseen has its own repeats
    t3_eps = {e for e, _ in budget.cell_episodes(next(c for c in specs if c.table == "t3"), order)}
    t1_eps = {r.dataset_episode for r in geonav_val_seen}
    assert t3_eps <= t1_eps


def test_runs_are_ordered_repeat_by_repeat() -> None:
    runs = runs_of(cells(Sizes(2, 1, 1, 1, repeats=3)), fake_order())
    repeats = [r.repeat for r in runs]
    assert repeats == sorted(repeats)


def test_plan_fits_the_budget_and_grows_with_it() -> None:
    order = fake_order(30)
    model = CostModel()
    small, large = plan(order, 1500.0, model=model), plan(order, 4000.0, model=model)
    assert small.estimate_s <= 1500.0 and large.estimate_s <= 4000.0
    assert large.sizes.t1_test > small.sizes.t1_test
    assert len(large.runs) > len(small.runs)
    assert plan(order, 1500.0, model=model).runs == small.runs  # same inputs, same plan


def test_a_tiny_budget_still_gets_every_table_a_row() -> None:
    p = plan(fake_order(), 1.0)
    assert p.estimate_s > p.budget_s
    assert p.sizes == Sizes(1, 1, 1, 1, repeats=5, other_repeats=2)
    assert {c.table for c in p.specs} == {"t1", "t3", "t5"}


def test_sizes_are_capped_by_the_episodes_available() -> None:
    order = fake_order(3)
    p = plan(order, 1e9)
    assert p.sizes.t1_test == 3 and p.sizes.t3 == 3
    lines = budget.describe(p)
    assert all(line["episodes"] == 9 for line in lines)


def test_missing_difficulties_are_simply_absent() -> None:
    order = {k: v for k, v in fake_order().items() if k[1] == "easy"}
    p = plan(order, 50.0)
    assert all(r.difficulty == "easy" for r in p.runs)
    assert all(line["episodes"] == line["per_difficulty"] for line in budget.describe(p))


def test_cost_model_counts_steps_and_llm_latency() -> None:
    m = CostModel(per_episode_s=1.0, per_step_s=0.1, steps={"geonav": 50.0, "random": 5.0}, llm_extra_s=20.0)
    assert m.run_s(budget.RANDOM) == 1.5
    assert m.run_s(GEONAV) == 6.0
    assert m.run_s(budget.GEONAV_LLM) == 26.0
    assert m.run_s(budget.altitude_variant(80.0)) == 6.0  # unknown labels cost like GeoNav


def test_variant_requests() -> None:
    req = budget.altitude_variant(20.0).request("m:1:0", seed=3, max_steps=150)
    assert req.altitude_m == 20.0 and req.seed == 3 and req.max_steps == 150
    assert budget.altitude_variant(50.0) is GEONAV
    abl = budget.ABLATION_ROWS[0][2].request("m:1:0", seed=0, max_steps=200)
    assert [a.value for a in abl.ablations] == ["no_hsg", "no_mns"]


def test_growth_favours_table1_on_test_unseen() -> None:
    p = plan(fake_order(30), 2500.0)
    assert p.sizes.t1_test > max(p.sizes.t1_val, p.sizes.t3, p.sizes.t5)
    assert p.estimate_s <= 2500.0
    # one more episode per difficulty in any group would not fit (or there is none left)
    for group in ("t1_test", "t1_val", "t3", "t5"):
        bigger = budget.runs_of(cells(budget.replace(p.sizes, **{group: getattr(p.sizes, group) + 1})), fake_order(30))
        assert budget.cost_s(bigger, CostModel()) > 2500.0 or getattr(p.sizes, group) == 30
