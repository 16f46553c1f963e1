"""Table assembly from per-episode rows, and the goal-progress extraction from traces."""

from __future__ import annotations

import math
from typing import Any

import pytest

from services.bench import tables
from services.bench.tables import aggregate, cell_id, stage_end_distances


def row(
    cell: str,
    repeat: int,
    episode: str,
    *,
    ne: float = 10.0,
    success: bool = True,
    osr: bool = True,
    spl: float = 0.5,
    status: str = "finished",
    difficulty: str = "easy",
    label: str = "geonav",
    **extra: Any,
) -> dict[str, Any]:
    metrics = {"ne": ne, "success": success, "oracle_success": osr, "spl": spl, "steps": 10}
    return {
        "cells": [cell],
        "repeat": repeat,
        "dataset_episode": episode,
        "status": status,
        "metrics": metrics if status == "finished" else None,
        "difficulty": difficulty,
        "label": label,
        **extra,
    }


T1 = cell_id("t1", "test_unseen", "geonav")


def test_aggregate_is_mean_over_episodes_then_mean_std_over_repeats() -> None:
    rows = [
        row(T1, 0, "a", ne=10.0, success=True, spl=1.0),
        row(T1, 0, "b", ne=30.0, success=False, spl=0.0),
        row(T1, 1, "a", ne=20.0, success=True, spl=0.5),
        row(T1, 1, "b", ne=40.0, success=True, spl=0.5),
    ]
    c = aggregate(rows)
    assert c.ne == [20.0, 30.0]
    assert c.sr == [50.0, 100.0]
    assert c.spl == [50.0, 50.0]
    assert (c.episodes, c.repeats, c.runs) == (2, 2, 4)
    assert tables.fmt(c.ne) == "25.0 ± 7.1"
    assert c.size == "2 × 2"


def test_failed_and_cancelled_runs_are_counted_not_averaged() -> None:
    rows = [row(T1, 0, "a"), row(T1, 0, "b", status="failed"), row(T1, 1, "a", status="cancelled")]
    c = aggregate(rows)
    assert (c.runs, c.failed, c.cancelled, c.repeats) == (1, 1, 1, 1)
    assert c.size == "1 × 1 (1 failed, 1 cut at the deadline)"
    assert tables.fmt([]) == "–"


def test_table1_has_every_split_and_agent_and_the_reference_column() -> None:
    rows = [
        row(cell_id("t1", s, a), 0, "x", label=a) for s in ("test_unseen", "val_seen") for a in ("random", "geonav")
    ]
    text = tables.table1(rows, ["random", "greedy", "geonav"])
    lines = text.splitlines()
    assert "reference: GeoNav paper" in lines[0]
    assert len(lines) == 2 + 3 * 3
    geonav_test = next(ln for ln in lines if ln.startswith("| geonav | test_unseen"))
    assert "73.5 / 25.9 / 41.6 / 16" in geonav_test and "1 × 1" in geonav_test
    greedy_val = next(ln for ln in lines if ln.startswith("| greedy | val_unseen"))
    assert "| – | – | – | – | 0 × 0 |" in greedy_val


def test_table2_reads_table1_test_runs_by_difficulty() -> None:
    rows = [
        row(T1, 0, "e", difficulty="easy", success=True),
        row(T1, 0, "h", difficulty="hard", success=False),
    ]
    text = tables.table2(rows, ["geonav"])
    easy = next(ln for ln in text.splitlines() if ln.startswith("| geonav | easy"))
    hard = next(ln for ln in text.splitlines() if ln.startswith("| geonav | hard"))
    assert "| 100.0 [21–100] |" in easy and "| 0.0 [0–79] |" in hard


def test_table3_rows_follow_the_paper_with_module_marks() -> None:
    rows = [row(cell_id("t3", "val_seen", "geonav no_scm"), 0, "a", label="geonav no_scm")]
    lines = tables.table3(rows).splitlines()[2:]
    assert [ln.split(" | ")[4] for ln in lines] == [
        "geonav no_hsg no_mns",
        "geonav no_mns",
        "geonav no_hsg",
        "geonav no_scm",
        "geonav",
    ]
    assert lines[3].startswith("| 4 |  | ✓ | ✓ | geonav no_scm | 10.0")
    assert lines[0].startswith("| 1 | ✓ |  |  |")


def test_table5_gives_our_gsd_and_the_papers() -> None:
    text = tables.table5([])
    assert "| 20 | 0.078 |" in text and "| 100 | 0.391 |" in text
    assert tables.gsd(50.0) == pytest.approx(100.0 / 512)
    assert "0.0417 / 49.41" in text


def stage(frm: str | None, to: str, step: int) -> dict[str, Any]:
    return {"kind": "stage", "data": {"from": frm, "to": to, "step": step}}


def test_stage_ends_read_the_trace_and_the_distances() -> None:
    entries = [
        {"kind": "plan", "data": {}},
        stage(None, "Navigate", 0),
        stage("Navigate", "Search", 3),
        {"kind": "decision", "data": {}},
        stage("Search", "Localize", 5),
    ]
    d = [100.0, 90.0, 80.0, 70.0, 60.0, 50.0, 40.0, 30.0]
    assert stage_end_distances(entries, d) == {"start": 100.0, "navigate": 70.0, "search": 50.0, "localize": 30.0}


def test_a_skipped_stage_ends_where_the_previous_one_did() -> None:
    entries = [stage(None, "Navigate", 0), stage("Navigate", "Localize", 2)]  # no MNS: no Search
    ends = stage_end_distances(entries, [100.0, 80.0, 60.0, 10.0])
    assert ends == {"start": 100.0, "navigate": 60.0, "search": 60.0, "localize": 10.0}


def test_two_navigate_subgoals_end_navigate_with_the_second() -> None:
    entries = [stage(None, "Navigate", 0), stage("Navigate", "Navigate", 2), stage("Navigate", "Search", 4)]
    ends = stage_end_distances(entries, [9.0, 8.0, 7.0, 6.0, 5.0, 4.0])
    assert ends is not None and ends["navigate"] == 5.0 and ends["search"] == 4.0 and ends["localize"] == 4.0


def test_stage_ends_clamp_out_of_range_steps_and_need_distances() -> None:
    assert stage_end_distances([stage(None, "Search", 0)], []) is None
    ends = stage_end_distances([stage(None, "Navigate", 0), stage("Navigate", "Search", 99)], [5.0, 4.0])
    assert ends == {"start": 5.0, "navigate": 4.0, "search": 4.0, "localize": 4.0}


def test_progress_averages_per_difficulty() -> None:
    ends = {"start": 100.0, "navigate": 50.0, "search": 40.0, "localize": 10.0}
    rows = [
        row(T1, 0, "a", stage_ends=ends),
        row(T1, 1, "a", stage_ends={k: v / 2 for k, v in ends.items()}),
        row(T1, 0, "h", difficulty="hard", status="failed", stage_ends=ends),
    ]
    p = tables.progress(rows)
    assert p["easy"]["n"] == 2 and p["easy"]["navigate"] == 37.5
    assert p["hard"]["n"] == 0 and math.isnan(p["hard"]["start"])
    text = tables.progress_table(p)
    assert "| easy | 75.0 | 37.5 | 30.0 | 7.5 | 2 |" in text
    assert "| hard | – | – | – | – | 0 |" in text


def test_failure_counts_per_variant() -> None:
    rows = [
        row(T1, 0, "a", failure="wrong_node"),
        row(T1, 1, "a", failure="wrong_node"),
        row(T1, 0, "b", failure="search_missed", label="geonav no_hsg"),
        row(T1, 0, "c"),
    ]
    counts = tables.failures(rows)
    assert counts["geonav"]["wrong_node"] == 2 and counts["geonav"]["controller"] == 0
    text = tables.failure_table(counts)
    assert text.splitlines()[2].startswith("| geonav | 0 | 0 | 0 | 0 | 0 | 0 | 0 | 2 |")
    assert tables.failure_table({}) == "(no unsuccessful GeoNav run)"


def test_cells_give_intervals_over_episodes_and_the_noise_spread_of_repeats() -> None:
    rows = [
        row(T1, rep, f"e{i}", success=i < 6, ne=float(i), spl=0.5 if i < 6 else 0.0)
        for i in range(10)
        for rep in (0, 1)
    ]
    rows.append(row(T1, 2, "e9", success=True))  # a third repeat of one episode
    c = aggregate(rows)
    lo, hi = c.sr_ci() or (0.0, 0.0)
    assert round(lo) == 31 and round(hi) == 83  # Wilson(6, 10): ten episodes, whatever the repeats
    ne = c.mean_ci("ne")
    assert ne is not None and ne[1] <= ne[0] <= ne[2]
    assert tables.noise_text(c).startswith("± ")
    assert tables.noise_text(aggregate([row(T1, 0, "a")])) == "–"  # one repeat: no noise column figure
