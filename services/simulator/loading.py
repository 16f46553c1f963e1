"""Which dataset the service serves: the implementation named in settings, built off the event loop."""

from __future__ import annotations

from collections.abc import Callable

from services.simulator.datasets import citynav as _citynav  # noqa: F401  (registers "citynav")
from services.simulator.synth import generate as _generate  # noqa: F401  (registers "synthetic")
from services.simulator.world import DATASETS, Dataset
from shared.settings import SimulatorSettings


def load_dataset(settings: SimulatorSettings, progress: Callable[[str], None] | None = None) -> Dataset:
    """The dataset of the settings, with its orthophotos decoded when ``preload_rasters``."""
    ds = DATASETS.get(settings.dataset).from_settings(settings, progress)
    if settings.preload_rasters:
        for world in ds.worlds():
            world.raster()
    return ds
