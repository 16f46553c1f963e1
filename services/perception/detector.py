"""The detector interface every backend implements, and the registry that picks one by name.

A backend turns a batch of RGB frames with their observation headers into world-referenced
:class:`Detection` lists. Backends register with ``@DETECTORS.register("name")``; the worker builds
the one its settings name through :func:`create_detector`, so routes and workers only know this ABC.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from shared.registry import Registry
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.settings import PerceptionWorkerSettings

RGBImage = NDArray[np.uint8]

#: Modules that register backends; imported on first use so a classical worker never imports torch.
BACKEND_MODULES = {
    "classical": "services.perception.backends.classical",
    "gdino_sam": "services.perception.backends.gdino_sam",
}


class Detector(ABC):
    """A batched detector: frames (N×N×3 RGB uint8) + headers + labels → detections per frame."""

    #: Labels may be empty (the backend then looks for every class it knows).
    accepts_empty_labels: bool = True
    #: The worker caps torch's intra-op threads before building a backend that uses torch.
    uses_torch: bool = False

    @classmethod  # noqa: B027 (an optional hook, empty by default)
    def check_settings(cls, settings: PerceptionWorkerSettings) -> None:
        """Cheap start-up checks (model directories exist and are complete); ConfigError if not."""

    def __init__(self, settings: PerceptionWorkerSettings) -> None:
        self.settings = settings
        self._warm = False

    @abstractmethod
    def detect(
        self, frames: Sequence[RGBImage], headers: Sequence[ObservationHeader], labels: Sequence[str]
    ) -> list[list[Detection]]:
        """One detection list per frame, in frame order; deterministic for equal inputs."""

    def warmup(self) -> None:
        """Run one representative pass so the first real frame pays no lazy-initialisation cost."""
        n = 512
        frame = np.full((n, n, 3), 96, dtype=np.uint8)
        header = ObservationHeader(
            episode_id="warmup", step=0, pose=(0.0, 0.0, 50.0, 0.0), ground_level=0.0, image_size=n
        )
        self.detect([frame], [header], ["car"])
        self._warm = True

    def readiness(self) -> str | None:
        """None when frames can be served, else why not."""
        return None if self._warm else "warming up"

    @property
    def device(self) -> str:
        return "cpu"


DETECTORS: Registry[Detector] = Registry("detector backend", Detector)


def detector_class(name: str) -> type[Detector]:
    """The registered class for ``name``, importing its module on first use."""
    module = BACKEND_MODULES.get(name)
    if module is not None:
        importlib.import_module(module)
    return DETECTORS.get(name)


def create_detector(settings: PerceptionWorkerSettings) -> Detector:
    """Build the backend the settings name; a bad name or model directory is a ConfigError."""
    return detector_class(settings.backend)(settings)
