"""The navigation report's cells: fixed sizes (whole split or 150), shared runs, repeat-major order."""

from __future__ import annotations

from services.bench import budget
from services.bench.budget import GEONAV, SAMPLE, cell_episodes, quotas, runs_of, sample, sections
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


def test_a_cell_is_the_whole_split_or_exactly_150_in_proportion() -> None:
    assert quotas({"easy": 10, "medium": 5, "hard": 0}) == {"easy": 10, "medium": 5, "hard": 0}
    counts = {"easy": 51, "medium": 49, "hard": 54}  # seed 11's test_unseen: 154 episodes
    q = quotas(counts)
    assert sum(q.values()) == SAMPLE and all(abs(q[d] - n * SAMPLE / 154) < 1 for d, n in counts.items())
    small = next(c for s in sections() for c in s.specs if c.split == "test_unseen")
    assert len(cell_episodes(small, fake_order(20))) == 60  # whole split
    assert len(cell_episodes(small, fake_order(80))) == SAMPLE  # 240 episodes: a 150 sample


def test_sections_cover_the_papers_tables_and_only_table_1_test_is_required() -> None:
    secs = {s.name: s for s in sections(llm=True)}
    assert [n for n, s in secs.items() if s.required] == ["t1_test"]
    assert {c.split for c in secs["t1_val"].specs} == {"val_unseen", "val_seen"}
    assert [c.variant.label for c in secs["t3"].specs] == [v.label for _, _, v in budget.ABLATION_ROWS]
    assert [c.variant.altitude_m for c in secs["t5"].specs] == [20.0, None, 80.0, 100.0]
    noise = {c.variant.agent: c for c in secs["noise"].specs}
    assert noise[AgentKind.GREEDY].repeats == 1 and noise[AgentKind.GEONAV].repeats == budget.NOISE_REPEATS - 1
    assert all(c.first_repeat == 1 for c in noise.values())
    assert [c.variant.reasoner_backend for c in secs["llm"].specs] == ["llm"]
    assert "llm" not in {s.name for s in sections()}


def test_shared_runs_are_submitted_once_and_nested() -> None:
    order = fake_order()
    specs = [c for s in sections() for c in s.specs]
    runs = runs_of(specs, order)
    keys = [r.key for r in runs]
    assert len(keys) == len(set(keys))
    geonav_val_seen = [r for r in runs if r.variant == GEONAV and r.split == "val_seen"]
    assert len(geonav_val_seen) == 60  # Table 1's val_seen run is also Table 3's and Table 5's row
    test_geonav = [r for r in runs if r.variant == GEONAV and r.split == "test_unseen"]
    assert len(test_geonav) == 60 * budget.NOISE_REPEATS


def test_runs_are_ordered_repeat_by_repeat() -> None:
    runs = runs_of([c for s in sections() for c in s.specs], fake_order())
    repeats = [r.repeat for r in runs]
    assert repeats == sorted(repeats)
