"""Scoring detections against ground truth: matching, per-class precision/recall, colour, error.

Objects (vehicles, buildings, trees): a detection matches a ground-truth object of the same class
whose centroid lies within max(2 m, half the object's length); matching is one-to-one, closest
pairs first.

Regions (roads, green space, parking lots): they are landmarks whose polygons usually run far out
of the frame, so their centroid is rarely in view and says nothing about a region detection. A
region detection matches a ground-truth region of its class when the detection's centroid lies
*inside* the region's polygon (one-to-one, largest detections first; a second piece of the same
region is a false positive). A region is scored when a fair part of it is in view (half of it, or
5 % of the frame), ignored when less is.

"Don't care" objects: a detection matched to one counts neither as a true nor as a false positive,
and an unmatched one is not a miss. They are objects only partly inside the frame (a detector
should not be punished for a car cut by the border, nor rewarded for guessing its centre) and
objects mostly hidden (≥ 50 % of their footprint) under what is drawn above them — tree canopies
over vehicles and roofs, roofs over vehicles — which no top-down camera can see.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from shapely import Point as ShapelyPoint
from shapely import Polygon as ShapelyPolygon
from shapely import make_valid, union_all

from shared.geometry import Pose4D, footprint, world_to_image
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import Color, ObjectClass

MIN_MATCH_M = 2.0
#: Classes matched by "detection centroid inside the ground-truth polygon".
REGION_CLASSES = frozenset({ObjectClass.ROAD, ObjectClass.GROUND, ObjectClass.PARKING_LOT})
#: A region is scored when this fraction of it, or this fraction of the frame, is in view.
REGION_MIN_OWN_FRACTION = 0.5
REGION_MIN_FRAME_FRACTION = 0.05
#: What hides what from above (the drawing order of a top-down scene).
OCCLUDERS: dict[ObjectClass, frozenset[ObjectClass]] = {
    ObjectClass.CAR: frozenset({ObjectClass.TREE_VEGETATION, ObjectClass.BUILDING}),
    ObjectClass.VAN_TRUCK: frozenset({ObjectClass.TREE_VEGETATION, ObjectClass.BUILDING}),
    ObjectClass.BUILDING: frozenset({ObjectClass.TREE_VEGETATION}),
}
MAX_HIDDEN = 0.5  # an object hidden this much or more is "don't care"


@dataclass(frozen=True)
class TruthObject:
    """One ground-truth object as the evaluator needs it."""

    label: ObjectClass
    centroid: tuple[float, float]
    length_m: float
    polygon: tuple[tuple[float, float], ...] = ()
    color: Color | None = None
    object_id: int = -1

    @property
    def radius(self) -> float:
        return max(MIN_MATCH_M, self.length_m / 2.0)

    @cached_property
    def shape(self) -> ShapelyPolygon | None:
        """The polygon as a (valid) shapely geometry; None without a polygon."""
        if len(self.polygon) < 3:
            return None
        poly = ShapelyPolygon(self.polygon)
        return poly if poly.is_valid else make_valid(poly)


@dataclass(frozen=True)
class InView:
    scored: list[TruthObject]  # fully inside the frame (regions: a fair part in view), visible
    ignored: list[TruthObject]  # "don't care": cut by the border, mostly hidden, a region barely in view


def _fraction_covered(obj: TruthObject, covers: Sequence[TruthObject]) -> float:
    shape = obj.shape
    if shape is None or shape.area <= 0:
        return 0.0
    parts = [c.shape for c in covers if c.shape is not None and c.shape.intersects(shape)]
    if not parts:
        return 0.0
    return float(shape.intersection(union_all(parts)).area / shape.area)


def in_view(truth: Iterable[TruthObject], header: ObservationHeader, *, margin_px: float = 0.0) -> InView:
    """Split the objects in view into scored and "don't care" ones (see the module docstring)."""
    pose = Pose4D(*header.pose)
    n = header.image_size
    lo, hi = -0.5 + margin_px, n - 0.5 - margin_px
    frame = ShapelyPolygon([(p.x, p.y) for p in footprint(pose, header.ground_level)])
    reach = (pose.z - header.ground_level) * math.sqrt(2.0)
    objects: list[TruthObject] = []
    regions: list[TruthObject] = []
    nearby: list[TruthObject] = []  # possible occluders
    for obj in truth:
        if obj.label in REGION_CLASSES:
            regions.append(obj)
            continue
        r, c = world_to_image(obj.centroid[0], obj.centroid[1], pose, header.ground_level, n)
        if lo <= float(r) <= hi and lo <= float(c) <= hi:
            objects.append(obj)
        if math.hypot(obj.centroid[0] - pose.x, obj.centroid[1] - pose.y) <= reach + obj.length_m:
            nearby.append(obj)
    scored: list[TruthObject] = []
    ignored: list[TruthObject] = []
    for obj in objects:
        if obj.polygon:
            pts = np.asarray(obj.polygon, dtype=np.float64)
            rr, cc = world_to_image(pts[:, 0], pts[:, 1], pose, header.ground_level, n)
            inside = bool((rr >= -0.5).all() and (rr <= n - 0.5).all() and (cc >= -0.5).all() and (cc <= n - 0.5).all())
        else:
            inside = True
        above = OCCLUDERS.get(obj.label, frozenset())
        if inside and above:
            covers = [o for o in nearby if o.label in above and o is not obj]
            inside = _fraction_covered(obj, covers) < MAX_HIDDEN
        (scored if inside else ignored).append(obj)
    for obj in regions:
        shape = obj.shape
        if shape is None or not shape.intersects(frame):
            continue
        visible = float(shape.intersection(frame).area)
        enough = visible >= REGION_MIN_OWN_FRACTION * shape.area or visible >= REGION_MIN_FRAME_FRACTION * frame.area
        (scored if enough else ignored).append(obj)
    return InView(scored, ignored)


@dataclass
class ClassScore:
    tp: int = 0
    fp: int = 0
    fn: int = 0
    color_right: int = 0
    color_top3_right: int = 0  # the true colour among the detection's color_distribution names
    color_total: int = 0
    errors: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        def ratio(a: int, b: int) -> float | None:
            return round(a / b, 4) if b else None

        errs = np.asarray(self.errors, dtype=np.float64)
        return {
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "precision": ratio(self.tp, self.tp + self.fp),
            "recall": ratio(self.tp, self.tp + self.fn),
            "color_accuracy": ratio(self.color_right, self.color_total),
            "color_top3": ratio(self.color_top3_right, self.color_total),
            "median_error_m": round(float(np.median(errs)), 3) if len(errs) else None,
            "p90_error_m": round(float(np.percentile(errs, 90)), 3) if len(errs) else None,
        }


Pair = tuple[float, int, int]  # (sort key, detection index, truth index)


def _distance_pairs(dets: Sequence[Detection], truths: Sequence[TruthObject]) -> list[Pair]:
    pairs = []
    for i, d in enumerate(dets):
        for j, t in enumerate(truths):
            dist = math.hypot(d.centroid.x - t.centroid[0], d.centroid.y - t.centroid[1])
            if dist <= t.radius:
                pairs.append((dist, i, j))
    return pairs


def _containment_pairs(dets: Sequence[Detection], truths: Sequence[TruthObject]) -> list[Pair]:
    pairs = []
    for i, d in enumerate(dets):
        point = ShapelyPoint(d.centroid.x, d.centroid.y)
        for j, t in enumerate(truths):
            if t.shape is not None and t.shape.contains(point):
                pairs.append((-d.area_m2, i, j))
    return pairs


@dataclass
class Scoreboard:
    classes: dict[ObjectClass, ClassScore] = field(default_factory=dict)
    frames: int = 0
    detect_s: float = 0.0
    detect_cpu_s: float = 0.0  # this process's CPU time in detect (the wall clock also counts waiting for a core)

    def cls(self, label: ObjectClass) -> ClassScore:
        return self.classes.setdefault(label, ClassScore())

    def add_frame(self, detections: Sequence[Detection], view: InView) -> None:
        self.frames += 1
        labels = {d.label for d in detections} | {t.label for t in view.scored} | {t.label for t in view.ignored}
        for label in sorted(labels, key=lambda c: c.value):
            dets = [d for d in detections if d.label is label]
            scored = [t for t in view.scored if t.label is label]
            ignored = [t for t in view.ignored if t.label is label]
            self._match(self.cls(label), dets, scored, ignored, region=label in REGION_CLASSES)

    @staticmethod
    def _match(
        score: ClassScore,
        dets: list[Detection],
        scored: list[TruthObject],
        ignored: list[TruthObject],
        *,
        region: bool = False,
    ) -> None:
        truths = scored + ignored
        pairs = _containment_pairs(dets, truths) if region else _distance_pairs(dets, truths)
        pairs.sort()
        used_d: set[int] = set()
        used_t: set[int] = set()
        for key, i, j in pairs:
            if i in used_d or j in used_t:
                continue
            used_d.add(i)
            used_t.add(j)
            if j >= len(scored):
                continue  # a "don't care" object: neither right nor wrong
            score.tp += 1
            if not region:
                score.errors.append(key)
            truth_color = truths[j].color
            if truth_color is not None:
                score.color_total += 1
                score.color_right += int(dets[i].color == truth_color)
                top = dets[i].color_distribution or {}
                score.color_top3_right += int(truth_color in top or dets[i].color == truth_color)
        score.fp += len(dets) - len(used_d)
        score.fn += sum(1 for j in range(len(scored)) if j not in used_t)

    def summary(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "frames_per_s": round(self.frames / self.detect_s, 2) if self.detect_s > 0 else None,
            "frames_per_s_cpu": round(self.frames / self.detect_cpu_s, 2) if self.detect_cpu_s > 0 else None,
            "classes": {c.value: s.summary() for c, s in sorted(self.classes.items(), key=lambda kv: kv[0].value)},
        }


def evaluate(
    frames: Iterable[tuple[Any, ObservationHeader, Sequence[TruthObject]]],
    detector: Any,
    labels: Sequence[str] = (),
    *,
    batch: int = 1,
) -> Scoreboard:
    """Detect every frame (``detector.detect``, timed) and score it against its ground truth."""
    import time

    board = Scoreboard()
    pending: list[tuple[Any, ObservationHeader, Sequence[TruthObject]]] = []

    def flush() -> None:
        started, cpu = time.perf_counter(), time.process_time()
        out = detector.detect([f for f, _, _ in pending], [h for _, h, _ in pending], list(labels))
        board.detect_s += time.perf_counter() - started
        board.detect_cpu_s += time.process_time() - cpu
        for (_, header, truth), dets in zip(pending, out, strict=True):
            board.add_frame(dets, in_view(truth, header))
        pending.clear()

    for item in frames:
        pending.append(item)
        if len(pending) >= batch:
            flush()
    if pending:
        flush()
    return board
