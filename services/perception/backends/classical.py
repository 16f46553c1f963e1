"""``classical``: the embedded OpenCV backend (CPU, no weights), the stack's default.

Two passes per frame, each at the resolution its objects need:

- regions (buildings, parking lots, roads, green space, trees) at 1/``region_scale`` resolution
  (:mod:`services.perception.backends.regions`);
- vehicles at full resolution inside the paved area (:mod:`services.perception.backends.vehicles`):
  pixels that differ from the local pavement colour, split into rectangles, named car or van/truck
  by their size in metres.

Every kernel is sized in metres through the frame's ground sample distance, so the same code works
from 10 m to 150 m of altitude. Nothing here reads ground truth or a renderer's palette.
"""

from __future__ import annotations

from collections.abc import Sequence

from services.perception.backends.regions import RegionParams, segment_regions
from services.perception.backends.vehicles import VehicleParams, find_vehicles
from services.perception.detector import DETECTORS, Detector, RGBImage
from services.perception.phrases import labels_by_class
from services.perception.projection import Blob, FrameGeometry, to_detection
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import ObjectClass
from shared.settings import PerceptionWorkerSettings

ALL_CLASSES = frozenset(ObjectClass) - {ObjectClass.OTHER}


@DETECTORS.register("classical")
class ClassicalDetector(Detector):
    def __init__(self, settings: PerceptionWorkerSettings) -> None:
        super().__init__(settings)
        self.regions = RegionParams()
        self.vehicles = VehicleParams()

    def detect(
        self, frames: Sequence[RGBImage], headers: Sequence[ObservationHeader], labels: Sequence[str]
    ) -> list[list[Detection]]:
        phrases = labels_by_class(tuple(labels))
        wanted = (set(phrases) & ALL_CLASSES) if labels else set(ALL_CLASSES)
        return [self._one(f, h, wanted, phrases) for f, h in zip(frames, headers, strict=True)]

    def _one(
        self, frame: RGBImage, header: ObservationHeader, wanted: set[ObjectClass], phrases: dict[ObjectClass, str]
    ) -> list[Detection]:
        geom = FrameGeometry.of(header)
        regions = segment_regions(frame, geom.gsd, self.regions)
        blobs: list[Blob] = []
        if wanted & {ObjectClass.CAR, ObjectClass.VAN_TRUCK}:
            blobs += find_vehicles(frame, regions.vehicle_area, geom.gsd, self.vehicles)
        blobs += [b for b in regions.blobs if b.label in wanted]
        out: list[Detection] = []
        for blob in sorted(blobs, key=lambda b: -b.score)[: self.settings.max_detections]:
            if blob.label not in wanted:
                continue
            det = to_detection(blob, geom, phrase=phrases.get(blob.label, blob.label.value))
            if det is not None:
                out.append(det)
        return out
