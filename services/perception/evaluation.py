"""Scoring detections against ground truth: matching, per-class precision/recall, colour, error.

A detection matches a ground-truth object of the same class whose centroid lies within
max(2 m, half the object's length); matching is one-to-one, closest pairs first. Objects that are
only partly in the frame are "don't care": a detection matched to one counts neither as a true nor
a false positive, and an unmatched one is not a miss (a detector should not be punished for a car
cut by the image border, nor rewarded for guessing its centre).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shared.geometry import Pose4D, world_to_image
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import Color, ObjectClass

MIN_MATCH_M = 2.0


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


@dataclass(frozen=True)
class InView:
    scored: list[TruthObject]  # fully inside the frame
    ignored: list[TruthObject]  # centroid inside, polygon partly outside


def in_view(truth: Iterable[TruthObject], header: ObservationHeader, *, margin_px: float = 0.0) -> InView:
    """Split objects whose centroid is in the frame into fully and partly visible ones."""
    pose = Pose4D(*header.pose)
    n = header.image_size
    lo, hi = -0.5 + margin_px, n - 0.5 - margin_px
    scored: list[TruthObject] = []
    ignored: list[TruthObject] = []
    for obj in truth:
        r, c = world_to_image(obj.centroid[0], obj.centroid[1], pose, header.ground_level, n)
        if not (lo <= float(r) <= hi and lo <= float(c) <= hi):
            continue
        if obj.polygon:
            pts = np.asarray(obj.polygon, dtype=np.float64)
            rr, cc = world_to_image(pts[:, 0], pts[:, 1], pose, header.ground_level, n)
            inside = bool((rr >= -0.5).all() and (rr <= n - 0.5).all() and (cc >= -0.5).all() and (cc <= n - 0.5).all())
        else:
            inside = True
        (scored if inside else ignored).append(obj)
    return InView(scored, ignored)


@dataclass
class ClassScore:
    tp: int = 0
    fp: int = 0
    fn: int = 0
    color_right: int = 0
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
            "median_error_m": round(float(np.median(errs)), 3) if len(errs) else None,
            "p90_error_m": round(float(np.percentile(errs, 90)), 3) if len(errs) else None,
        }


@dataclass
class Scoreboard:
    classes: dict[ObjectClass, ClassScore] = field(default_factory=dict)
    frames: int = 0
    detect_s: float = 0.0

    def cls(self, label: ObjectClass) -> ClassScore:
        return self.classes.setdefault(label, ClassScore())

    def add_frame(self, detections: Sequence[Detection], view: InView) -> None:
        self.frames += 1
        labels = {d.label for d in detections} | {t.label for t in view.scored} | {t.label for t in view.ignored}
        for label in sorted(labels, key=lambda c: c.value):
            dets = [d for d in detections if d.label is label]
            scored = [t for t in view.scored if t.label is label]
            ignored = [t for t in view.ignored if t.label is label]
            self._match(self.cls(label), dets, scored, ignored)

    @staticmethod
    def _match(score: ClassScore, dets: list[Detection], scored: list[TruthObject], ignored: list[TruthObject]) -> None:
        truths = scored + ignored
        pairs = []
        for i, d in enumerate(dets):
            for j, t in enumerate(truths):
                dist = math.hypot(d.centroid.x - t.centroid[0], d.centroid.y - t.centroid[1])
                if dist <= t.radius:
                    pairs.append((dist, i, j))
        pairs.sort()
        used_d: set[int] = set()
        used_t: set[int] = set()
        for dist, i, j in pairs:
            if i in used_d or j in used_t:
                continue
            used_d.add(i)
            used_t.add(j)
            if j >= len(scored):
                continue  # a partly visible object: neither right nor wrong
            score.tp += 1
            score.errors.append(dist)
            truth_color = truths[j].color
            if truth_color is not None:
                score.color_total += 1
                score.color_right += int(dets[i].color == truth_color)
        score.fp += len(dets) - len(used_d)
        score.fn += sum(1 for j in range(len(scored)) if j not in used_t)

    def summary(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "frames_per_s": round(self.frames / self.detect_s, 2) if self.detect_s > 0 else None,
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
        started = time.perf_counter()
        out = detector.detect([f for f, _, _ in pending], [h for _, h, _ in pending], list(labels))
        board.detect_s += time.perf_counter() - started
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
