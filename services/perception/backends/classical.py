"""``classical``: the embedded OpenCV backend (CPU, no weights), the stack's default.

Per frame:

1. **Canvas** (:mod:`canvas`): the frame is area-averaged to about 0.4 m a pixel whatever the
   altitude, and rotated so that the view's street grid is upright — every later step works on
   upright rectangles, box sums and axis-aligned kernels.
2. **Cues** (:mod:`masks`): vegetation (and its dark part, tree crowns), colour edges, uniform
   patches, long uniform runs.
3. **Roofs** (:mod:`buildings`): uniform patches, facets merged into pitched roofs, roof or ground
   decided by roofing colour, pitch or a cast shadow; small roofs (sheds) as compact blobs in
   gardens.
4. **Vehicles** (:mod:`vehicles`): contrast against the nearest ground surface (:mod:`contrast`)
   off roofs and vegetation, box seeds and a two-stage box fit; car or van/truck by size, then by
   the roof seen along the vehicle (:mod:`vehicle_kinds`).
5. **Regions** (:mod:`regions`): tree crowns, green space, streets (one per direction), parking
   lots (paved blocks with parked vehicles).
6. **Detections** (:mod:`output`): canvas → frame → world in one projection, colours and
   embeddings in one batch.

Every size is metres through the frame's ground sample distance. Nothing here reads ground truth
or a renderer's palette.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import u8
from services.perception.backends.buildings import (
    RoofParams,
    Roofs,
    SmallRoofParams,
    SmallRoofs,
    UprightBoxes,
    find_roofs,
    find_small_roofs,
)
from services.perception.backends.canvas import Canvas, make_canvas
from services.perception.backends.contrast import ContrastParams, surface_contrast
from services.perception.backends.exposure import LightParams, normalise_light
from services.perception.backends.masks import MaskParams, compute_masks, ground_surfaces
from services.perception.backends.output import CanvasObject, build_detections, grid_samples, grid_samples_batch
from services.perception.backends.regions import Region, RegionParams, find_regions
from services.perception.backends.vehicle_kinds import KindParams, name_kinds, roof_runs
from services.perception.backends.vehicles import VehicleBoxes, VehicleParams, find_vehicles, plausible
from services.perception.detector import DETECTORS, Detector, RGBImage
from services.perception.phrases import labels_by_class
from services.perception.projection import FrameGeometry
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import ObjectClass
from shared.settings import PerceptionWorkerSettings

ALL_CLASSES = frozenset(ObjectClass) - {ObjectClass.OTHER}
VEHICLES = frozenset({ObjectClass.CAR, ObjectClass.VAN_TRUCK})
REGIONS = frozenset({ObjectClass.ROAD, ObjectClass.PARKING_LOT, ObjectClass.GROUND, ObjectClass.TREE_VEGETATION})
_SQUARE3 = np.ones((3, 3), np.uint8)
#: where a vehicle's colour is read (fractions of its length and width): bonnet, roof and boot
#: whichever way it faces — never the windscreen, rear window or side windows
_BODY_U = np.array([-0.42, -0.38, -0.34, -0.3, -0.07, -0.02, 0.02, 0.07, 0.3, 0.34, 0.38, 0.42])
_BODY_V = np.array([-0.25, -0.1, 0.1, 0.25])


@DETECTORS.register("classical")
class ClassicalDetector(Detector):
    def __init__(self, settings: PerceptionWorkerSettings) -> None:
        super().__init__(settings)
        self.masks = MaskParams()
        self.roofs = RoofParams()
        self.small_roofs = SmallRoofParams()
        self.contrast = ContrastParams()
        self.vehicles = VehicleParams()
        self.kinds = KindParams()
        self.regions = RegionParams()
        self.light = LightParams()
        #: called with a stage name as each stage ends (the benchmark's per-stage timing); None: off
        self.clock: Callable[[str], None] | None = None

    def detect(
        self, frames: Sequence[RGBImage], headers: Sequence[ObservationHeader], labels: Sequence[str]
    ) -> list[list[Detection]]:
        phrases = labels_by_class(tuple(labels))
        wanted = (set(phrases) & ALL_CLASSES) if labels else set(ALL_CLASSES)
        return [self._one(f, h, wanted, phrases) for f, h in zip(frames, headers, strict=True)]

    def _one(
        self, frame: RGBImage, header: ObservationHeader, wanted: set[ObjectClass], phrases: dict[ObjectClass, str]
    ) -> list[Detection]:
        if not wanted:
            return []
        tick = self.clock or _no_clock
        geom = FrameGeometry.of(header)
        canvas = normalise_light(make_canvas(frame, geom.gsd), self.light)
        tick("canvas")
        masks = compute_masks(canvas, self.masks)
        surface = ground_surfaces(canvas, masks, self.masks)
        tick("cues")
        roofs = find_roofs(canvas, masks, self.roofs)
        objects: list[CanvasObject] = []
        if ObjectClass.BUILDING in wanted:
            objects += _roof_objects(roofs)
            small = find_small_roofs(canvas, masks, self.small_roofs)
            objects += [o for o in _small_roof_objects(small) if not _inside_mask(roofs.mask, o.cx, o.cy)]
        tick("roofs")
        boxes: VehicleBoxes | None = None
        if wanted & (VEHICLES | {ObjectClass.PARKING_LOT}):
            zone = cv2.bitwise_and(canvas.valid, cv2.bitwise_and(1 - masks.vegetation, 1 - roofs.mask))
            zone = u8(cv2.erode(u8(zone), _SQUARE3))
            contrast = surface_contrast(canvas, surface, zone, self.contrast)
            boxes = find_vehicles(canvas, contrast.evidence, zone, self.vehicles)
            kinds = roof_runs(frame, canvas, boxes, self.kinds, contrast.ground(boxes.cx, boxes.cy))
            kept = plausible(frame, canvas, boxes, masks.value_sums, self.vehicles, keep=kinds.van_roof(self.kinds))
            boxes = name_kinds(boxes.take(kept), kinds.take(kept), self.kinds)
            shade = contrast.shade(boxes.cx, boxes.cy)
            objects += [o for o in _vehicle_objects(boxes, shade) if o.label in wanted]
        tick("vehicles")
        if wanted & REGIONS:
            vmask, centres = _vehicle_mask(boxes, canvas.size)
            regions = find_regions(canvas, masks, surface, roofs.mask, vmask, centres, wanted, self.regions)
            objects += [_region_object(r, canvas) for r in regions]
        tick("regions")
        objects.sort(key=lambda o: -o.score)
        out = build_detections(frame, canvas, geom, objects[: self.settings.max_detections], phrases)
        tick("detections")
        return out


def _no_clock(stage: str) -> None:
    """The default clock: timing off."""


def _inside_mask(mask: NDArray[np.uint8], x: float, y: float) -> bool:
    h, w = mask.shape
    return bool(mask[min(max(round(y), 0), h - 1), min(max(round(x), 0), w - 1)])


def _roof_objects(r: Roofs) -> list[CanvasObject]:
    return _upright_box_objects(r, [float(v) for v in r.score], spread=0.35)


def _small_roof_objects(r: SmallRoofs) -> list[CanvasObject]:
    # Small roofs are found by shape alone, so their score is a fixed, lower confidence.
    return _upright_box_objects(r, [0.6] * len(r), spread=0.25)


def _upright_box_objects(r: UprightBoxes, scores: list[float], spread: float) -> list[CanvasObject]:
    """Roof boxes as canvas objects; ``spread`` is how far (as a fraction of the side) colour samples reach."""
    if not len(r):
        return []
    w, h = r.x1 - r.x0, r.y1 - r.y0
    mx, my = (r.x0 + r.x1) / 2.0 - 0.5, (r.y0 + r.y1) / 2.0 - 0.5
    samples = grid_samples_batch(mx, my, spread * w, spread * h, 8, 6)
    a, b, c, d = r.x0 - 0.5, r.y0 - 0.5, r.x1 - 0.5, r.y1 - 0.5
    polygons = np.stack([np.stack([a, b], 1), np.stack([c, b], 1), np.stack([c, d], 1), np.stack([a, d], 1)], 1)
    extent = np.minimum(1.0, r.area / np.maximum(w * h, 1.0)).tolist()
    wl, hl, cx, cy, area = w.tolist(), h.tolist(), r.cx.tolist(), r.cy.tolist(), r.area.tolist()
    return [
        CanvasObject(
            label=ObjectClass.BUILDING,
            score=score,
            polygon=polygons[i],
            cx=cx[i],
            cy=cy[i],
            area_px=area[i],
            length_px=max(wl[i], hl[i]),
            width_px=min(wl[i], hl[i]),
            horizontal=wl[i] >= hl[i],
            samples=samples[i],
            extent=extent[i],
        )
        for i, score in enumerate(scores)
    ]


def _vehicle_objects(b: VehicleBoxes, shade: NDArray[np.float64]) -> list[CanvasObject]:
    k = len(b)
    if not k:
        return []
    # colour sample points of every box at once: (along, across) offsets, turned with the box
    along = _BODY_U[None, None, :] * b.length[:, None, None]  # K×1×U
    across = _BODY_V[None, :, None] * b.width[:, None, None]  # K×V×1
    along, across = np.broadcast_arrays(along, across)
    hz = b.horizontal[:, None, None]
    sx = b.cx[:, None, None] + np.where(hz, along, across)
    sy = b.cy[:, None, None] + np.where(hz, across, along)
    samples = np.stack([sx.reshape(k, -1), sy.reshape(k, -1)], axis=2)
    corners = b.all_corners()
    ln, wd = b.length.tolist(), b.width.tolist()
    cx, cy, score, light = b.cx.tolist(), b.cy.tolist(), b.score.tolist(), shade.tolist()
    horizontal = b.horizontal.tolist()
    return [
        CanvasObject(
            label=b.label[i],
            score=score[i],
            polygon=corners[i],
            cx=cx[i],
            cy=cy[i],
            area_px=ln[i] * wd[i],
            length_px=ln[i],
            width_px=wd[i],
            horizontal=horizontal[i],
            samples=samples[i],
            extent=1.0,
            light=light[i],
        )
        for i in range(k)
    ]


def _vehicle_mask(boxes: VehicleBoxes | None, size: int) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    mask = np.zeros((size, size), np.uint8)
    if boxes is None or not len(boxes):
        return mask, np.zeros((0, 2))
    c = boxes.all_corners()
    lo = np.floor(c.min(axis=1) + 0.5).astype(int).tolist()
    hi = np.ceil(c.max(axis=1) + 0.5).astype(int).tolist()
    for (ax, ay), (bx, by) in zip(lo, hi, strict=True):
        mask[max(0, ay) : by, max(0, ax) : bx] = 1
    return mask, np.stack([boxes.cx, boxes.cy], axis=1)


def _region_object(r: Region, canvas: Canvas) -> CanvasObject:
    x0, y0 = r.contour.min(axis=0)
    x1, y1 = r.contour.max(axis=0)
    w, h = float(x1 - x0 + 1.0), float(y1 - y0 + 1.0)
    half = 1.5 / canvas.gsd
    return CanvasObject(
        label=r.label,
        score=r.score,
        polygon=r.contour,
        cx=r.cx,
        cy=r.cy,
        area_px=r.area,
        length_px=max(w, h),
        width_px=min(w, h),
        horizontal=w >= h,
        samples=grid_samples(r.cx, r.cy, half, half, 8, 6),
        extent=float(min(1.0, r.area / max(w * h, 1.0))),
    )
