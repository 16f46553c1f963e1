"""The tuning ledger parses, and never lists the held-out combination's parts."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.bench.ledger import read_ledger, tuned_on
from services.bench.matrix import role_of
from services.simulator.synth.combos import HELD_OUT, Combination
from shared.errors import ConfigError


def test_ledger_parses_and_names_commits():
    entries = read_ledger()
    assert entries
    assert all(e.commit and e.what for e in entries)


def test_no_ledger_row_touches_a_held_out_part():
    for e in read_ledger():
        assert e.family not in ("*", HELD_OUT.family), e
        assert e.style not in ("*", HELD_OUT.style), e
        assert e.voice not in ("*", HELD_OUT.voice), e


def test_a_ledger_world_is_a_training_world():
    assert tuned_on(101, Combination(), "test_unseen")
    assert not tuned_on(101, Combination("suburban", "summer", "plain"), "test_unseen")
    assert role_of(Combination(), 101, "test_unseen") == "training"
    assert role_of(Combination("suburban", "summer", "plain"), 101, "test_unseen") == "tuned"
    assert role_of(Combination("mixed", "summer", "plain"), 101, "test_unseen") == "untuned"
    assert role_of(HELD_OUT, 31, "test_unseen") == "held-out"


def test_malformed_ledger_names_the_row(tmp_path: Path):
    bad = tmp_path / "ledger.md"
    bad.write_text(
        "| seed | family | style | voice | split | what was chosen | commit |\n"
        "|---|---|---|---|---|---|---|\n| 1 | x |\n"
    )
    with pytest.raises(ConfigError, match="row 3"):
        read_ledger(bad)
