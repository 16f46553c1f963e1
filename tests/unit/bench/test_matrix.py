"""The generalisation matrix's summaries and its Markdown, from per-episode rows."""

from __future__ import annotations

import json
from pathlib import Path

from services.bench.matrix import default_combinations, summarise
from services.bench.matrix_doc import RESULTS, markdown, section
from services.simulator.synth.combos import HELD_OUT, Combination


def _row(label: str, success: bool, failure: str | None = None) -> dict[str, object]:
    return {
        "label": label,
        "metrics": {"success": success, "spl": 0.5 if success else 0.0, "ne": 10.0 if success else 80.0},
        "failure": failure,
    }


def test_summary_counts_successes_with_a_wilson_interval():
    rows = [_row("geonav", True)] * 6 + [_row("geonav", False, "wrong_node")] * 4 + [_row("greedy", False)] * 10
    cell = summarise(Combination(), "tuned", rows, ["geonav", "greedy"])
    g = cell["agents"]["geonav"]
    assert (g["n"], g["successes"], g["sr"]) == (10, 6, 60.0)
    lo, hi = g["sr_ci"]
    assert 26 < lo < 32 and 83 < hi < 88  # Wilson(6, 10) = [31.3, 83.2] %
    assert g["failures"] == {"wrong_node": 4}
    assert cell["agents"]["greedy"]["sr"] == 0.0 and cell["agents"]["greedy"]["sr_ci"][0] == 0.0


def test_default_matrix_covers_every_family_and_style_and_the_held_out_combination():
    combos = default_combinations()
    assert HELD_OUT in combos
    assert {c.family for c in combos} == {"grid", "suburban", "mixed"}
    assert {c.style for c in combos} == {"classic", "summer", "overcast", "dusk"}
    assert len(combos) == len(set(combos))


def test_section_renders_the_results_file_and_marks_the_held_out_row(tmp_path: Path):
    cells = [
        summarise(Combination(), "tuned", [_row("geonav", True)], ["geonav"]),
        summarise(HELD_OUT, "held-out", [_row("geonav", False, "wrong_node")], ["geonav"]),
    ]
    result = {"seed": 31, "blocks": 4, "split": "test_unseen", "held_out": HELD_OUT.label, "cells": cells}
    (tmp_path / RESULTS).parent.mkdir(parents=True)
    (tmp_path / RESULTS).write_text(json.dumps(result))
    text = section(tmp_path)
    assert "**held-out**" in text and HELD_OUT.label in text
    assert markdown(result).count("\n") == 3  # header, rule, two rows
    assert "Not run yet" in section(tmp_path / "nowhere")


def test_bench_nav_table_shows_a_wilson_interval_over_distinct_episodes():
    from services.bench.campaign import Cell, table

    cell = Cell(sr=[50.0, 50.0], n=4, outcomes={"a": [True, True], "b": [False, False]})
    text = table({("geonav", "test_unseen"): cell}, ["agent", "split"])
    assert "SR 95 % CI" in text.splitlines()[0]
    assert "(n=2)" in text  # two episodes, whatever the repeats


def test_a_run_that_errored_counts_as_a_failure_not_as_a_smaller_sample():
    errored = {"label": "geonav", "metrics": None, "failure": "run_error"}
    cell = summarise(Combination(), "tuned", [_row("geonav", True), errored], ["geonav"])
    g = cell["agents"]["geonav"]
    assert (g["n"], g["successes"], g["sr"], g["errors"]) == (2, 1, 50.0, 1)
    assert g["spl"] == 25.0  # the errored run's SPL is 0
    assert g["ne_median_m"] == 10.0  # NE needs a final position: the errored run is left out
