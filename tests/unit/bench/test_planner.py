"""The bench planner: it measures the machine with the clock it is given, then keeps or skips whole
sections; required sections and every sample size stay whatever the machine's speed."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.bench import planner
from services.bench.planner import Machine, Section, measure, schedule


class FakeClock:
    """A clock that only moves when the fake workload says so: no waiting, no timing noise."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def work(self, seconds: float) -> object:
        self.now += seconds
        return None


def test_the_slowdown_is_the_median_workload_time_over_the_reference() -> None:
    clock = FakeClock()
    times = iter([1.8, 50.0, 1.8])  # one burst of another engineer's job is not the machine's speed
    m = measure(clock, lambda: clock.work(next(times)), cores=2)
    assert m.slowdown == pytest.approx(1.8 / planner.REFERENCE_WORK_S)
    assert (m.workers, m.parallel) == (2, 8)
    assert Machine(1.0, 8).workers == 8 and Machine(1.0, 8).parallel == 32


def test_more_cores_shorten_parallel_work_not_serial_work() -> None:
    assert Machine(1.0, 4).wall_s(100.0, 10.0) == pytest.approx(60.0)
    assert Machine(2.0, 2).wall_s(100.0, 10.0) == pytest.approx(220.0)


SECTIONS = [
    Section("t1_test", "Table 1 test", True, {("geonav", "e1", 0): 600.0}),
    Section("headline", "matrix headline", True, {("held-out", 61): 300.0}, fixed_s=100.0),
    Section("t1_val", "Table 1 val", False, {("geonav", "v1", 0): 900.0}),
    Section("t3", "Table 3", False, {("geonav", "v1", 0): 900.0, ("geonav no_scm", "v1", 0): 400.0}),
    Section("noise", "noise repeats", False, {("geonav", "e1", 1): 2000.0}),
    Section("t5", "Table 5", False, {("geonav 20m", "v1", 0): 200.0}),
]


def test_a_fast_machine_runs_everything_that_fits() -> None:
    s = schedule(SECTIONS, 3600.0, Machine(1.0, 2))
    assert s.kept == ("t1_test", "headline", "t1_val", "t3", "t5")
    assert s.estimates["t3"] == pytest.approx(400.0)  # Table 3's plain row is Table 1's val run: paid once
    assert [n for n, _, _ in s.skipped] == ["noise"]
    assert s.estimate_s <= 3600.0


def test_a_slow_machine_skips_whole_sections_and_keeps_the_required_ones() -> None:
    clock = FakeClock()
    slow = measure(clock, lambda: clock.work(1.5 * planner.REFERENCE_WORK_S), cores=2)
    s = schedule(SECTIONS, 2500.0, slow)
    assert s.kept == ("t1_test", "headline", "t5")  # the dear sections go whole; a cheap later one still fits
    assert [n for n, _, _ in s.skipped] == ["t1_val", "t3", "noise"]
    crawl = schedule(SECTIONS, 3600.0, Machine(10.0, 2))
    assert crawl.kept == ("t1_test", "headline")  # over budget, but a required sample is not negotiable
    assert crawl.estimate_s > 3600.0
    described = crawl.describe()
    assert [k["name"] for k in described["skipped"]] == ["t1_val", "t3", "noise", "t5"]


def test_the_bench_sections_refuse_ledger_seeds_and_price_every_part(tmp_path: Path) -> None:
    from services.bench import fullplan
    from services.bench.navreport import QUICK
    from shared.errors import ConfigError

    world = tmp_path / "w"
    (world / "citynav").mkdir(parents=True)
    (world / "citynav" / "citynav_test_unseen_easy.json").write_text("[" + ",".join(["{}"] * 12) + "]")
    secs = fullplan.sections(QUICK, world, fullplan.QUICK_MATRIX, quick=True)
    names = [s.name for s in secs]
    assert names[:3] == ["perf", "t1_test", "headline"] and "pages" in names
    assert all(s.required == (s.name in {"perf", "t1_test", "headline"}) for s in secs)
    t1 = next(s for s in secs if s.name == "t1_test")
    assert len(t1.work) == 3 * 12  # three agents × the whole (12-episode) split
    with pytest.raises(ConfigError, match="tuning ledger"):
        fullplan.sections(QUICK, world, fullplan.MatrixSettings(seeds=(61, 101)), quick=True)


def test_the_quick_plan_fits_its_three_minutes_on_the_reference_machine(tmp_path: Path) -> None:
    """``make bench-quick`` promises 3 minutes: its required sections, priced at the reference speed on
    a world of the quick world's size (6 easy test_unseen episodes), stay inside; the full plan's
    headline is untouched by the quick cuts (both headline rows, three agents, 200 steps)."""
    from services.bench import fullplan, report
    from services.bench.navreport import QUICK

    world = tmp_path / "w"
    (world / "citynav").mkdir(parents=True)
    (world / "citynav" / "citynav_test_unseen_easy.json").write_text("[" + ",".join(["{}"] * 6) + "]")
    required = [s for s in fullplan.sections(QUICK, world, fullplan.QUICK_MATRIX, quick=True) if s.required]
    s = schedule(required, report.QUICK_LIMIT_S, Machine(1.0, 2))
    assert s.kept == ("perf", "t1_test", "headline") and s.estimate_s <= report.QUICK_LIMIT_S
    full = fullplan.FULL_MATRIX
    assert len(full.headline) == 2 and len(full.agents) == 3 and full.max_steps == 200


def test_a_run_slower_than_planned_drops_optional_sections_it_no_longer_has_time_for() -> None:
    quiet = schedule(SECTIONS, 3600.0, Machine(1.0, 2))  # planned on a quiet minute: t1_val, t3, t5 fit
    seen = planner.observed_slowdown(quiet, ["t1_test"], 1800.0)  # Table 1 took 3× its estimate
    assert seen == pytest.approx(3.0)
    later = planner.replan(quiet, SECTIONS, ["t1_test"], 2000.0, seen)  # and the start of the stack too
    assert later.kept == ("t1_test", "headline")  # required still runs; the dear optional ones go
    assert later.estimates["headline"] == pytest.approx(1200.0)  # re-priced at 3×
    assert later.replans[-1] == {
        "after": ["t1_test"],
        "spent_s": 2000.0,
        "was": 1.0,
        "slowdown": 3.0,
        "dropped": ["t1_val", "t3", "t5"],
    }
    assert later.describe()["replans"][-1]["dropped"] == ["t1_val", "t3", "t5"]


def test_a_re_plan_does_not_charge_again_for_work_a_finished_section_shared() -> None:
    plan = schedule(SECTIONS, 100_000.0, Machine(1.0, 2))
    later = planner.replan(plan, SECTIONS, ["t1_test", "headline", "t1_val"], 1900.0, 1.0)
    assert later.estimates["t3"] == pytest.approx(400.0)  # its plain row ran with Table 1's val split
    assert later.kept == plan.kept
    assert later.estimate_s == pytest.approx(1900.0 + 400.0 + 2000.0 + 200.0)


def test_the_document_says_what_a_re_plan_dropped_and_the_first_measured_speed() -> None:
    from services.bench.document import plan_text

    quiet = schedule(SECTIONS, 3600.0, Machine(0.5, 2))
    later = planner.replan(quiet, SECTIONS, ["t1_test"], 2000.0, 3.0)
    text = plan_text(later.describe())
    assert text.startswith("The planner measured a slowdown of 0.50×")
    assert "Re-planned after `t1_test` (33 min in) at the slowdown that run showed, 3.00×: dropped `t1_val`" in text
