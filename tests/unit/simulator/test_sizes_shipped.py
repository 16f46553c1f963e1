"""The CityRefer size table ships with the repository: the same seed gives the same bytes everywhere."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from services.simulator.synth.generate import SyntheticDataset
from services.simulator.synth.sizes import LABEL_BUILDING, LABEL_CAR, LABEL_PARKING, SHIPPED_SIZES, load_sizes

REPO = Path(__file__).resolve().parents[3]
REALDATA_TABLE = REPO.parent / "shared" / "realdata" / "cityrefer-meta" / "bbox_size.csv"

_HASH_SCRIPT = """
import hashlib, sys
from services.simulator.synth.generate import SyntheticDataset
d = SyntheticDataset(seed=3, blocks=1, size_m=160.0)
h = hashlib.sha256(d.sizes.source.encode())
for b in d.blocks:
    h.update(b.raster.tobytes())
    for e in b.episodes:
        h.update(e.instruction.encode())
print(h.hexdigest())
"""


def _hash_in_process() -> str:
    d = SyntheticDataset(seed=3, blocks=1, size_m=160.0)
    h = hashlib.sha256(d.sizes.source.encode())
    for b in d.blocks:
        h.update(b.raster.tobytes())
        for e in b.episodes:
            h.update(e.instruction.encode())
    return h.hexdigest()


def test_shipped_table_is_the_default_with_its_notice():
    assert SHIPPED_SIZES.is_file()
    notice = (SHIPPED_SIZES.parent / "LICENSE-CityRefer.txt").read_text()
    assert "MIT License" in notice and "cityrefer_bbox_size.csv" in notice
    table = load_sizes(SHIPPED_SIZES)
    assert table.source.startswith("cityrefer_bbox_size.csv sha256:")
    assert all(len(table.boxes[label]) >= 20 for label in (LABEL_BUILDING, LABEL_PARKING, LABEL_CAR))
    assert SyntheticDataset(seed=3, blocks=1, size_m=160.0).sizes.source == table.source


def test_shipped_table_equals_the_cityrefer_release():
    if not REALDATA_TABLE.is_file():
        pytest.skip(f"{REALDATA_TABLE} is absent (the CityRefer metadata lives in ../shared/realdata)")
    assert SHIPPED_SIZES.read_bytes() == REALDATA_TABLE.read_bytes()


@pytest.mark.slow
def test_generation_is_the_same_without_shared(tmp_path):
    """A checkout with no ``../shared`` and an empty ``GEONAV_REALDATA_DIR`` generates the same bytes."""
    checkout = tmp_path / "checkout"
    for package in ("services", "shared"):
        shutil.copytree(REPO / package, checkout / package, ignore=shutil.ignore_patterns("__pycache__"))
    assert not (tmp_path / "shared").exists()
    empty = tmp_path / "realdata"
    empty.mkdir()
    env = {**os.environ, "GEONAV_REALDATA_DIR": str(empty), "PYTHONPATH": str(checkout)}
    out = subprocess.run(
        [sys.executable, "-c", _HASH_SCRIPT], cwd=checkout, env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == _hash_in_process()
