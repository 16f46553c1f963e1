"""A small synthetic world, generated once per test session and read back with the CityNav loader."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.simulator.datasets.citynav import CityNavDataset
from services.simulator.datasets.writer import write_dataset
from services.simulator.synth.generate import SyntheticDataset

SEED = 11


@pytest.fixture(scope="session")
def synth() -> SyntheticDataset:
    """Two 300 m blocks (one seen, one unseen) with the built-in size distributions."""
    return SyntheticDataset(seed=SEED, blocks=2, size_m=300.0, mpp=0.25, sizes_path=None)


@pytest.fixture(scope="session")
def world_dir(synth: SyntheticDataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(synth, tmp_path_factory.mktemp("sim") / "world")


@pytest.fixture(scope="session")
def dataset(world_dir: Path) -> CityNavDataset:
    return CityNavDataset(world_dir)
