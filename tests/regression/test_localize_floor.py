"""Localize on ground-truth scene graphs of a small fixed world: the success count never falls silently."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.bench.localize import LocalizePlan, run_localize
from services.simulator.datasets.writer import write_dataset
from services.simulator.synth.combos import Combination
from services.simulator.synth.generate import SyntheticDataset
from tests.regression.floor import check, floor

pytestmark = pytest.mark.slow


def test_localize_on_ground_truth_keeps_its_floor(tmp_path: Path):
    w = floor("localize_ground_truth")["world"]
    combo = Combination(w["family"], w["style"], w["voice"])
    ds = SyntheticDataset(seed=w["seed"], blocks=w["blocks"], size_m=w["size_m"], combo=combo)
    world = write_dataset(ds, tmp_path / "world")
    result = run_localize(LocalizePlan(world=world, split=None))
    ok = sum(1 for r in result.rows if r.success)
    print(f"localize floor: {ok}/{len(result.rows)}")
    check("localize_ground_truth", len(result.rows), ok)
