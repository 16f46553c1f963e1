"""Self-contained synthetic test frames with ground truth, independent of the simulator.

Used by the unit tests and as the fallback of the benchmark when no simulator world is given: a
textured grass background, a road, a parking lot with rows of jittered-colour cars (and a van),
roofs with cast shadows and trees, with sensor noise. Objects are painted in image space and their
ground truth is projected with the same ``image_to_world`` the detectors use, so a test of the
detector is a test of segmentation, not of a second geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from shared.geometry import Pose4D, image_to_world
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import Color, ObjectClass

_PAINT: dict[Color, tuple[int, int, int]] = {
    Color.WHITE: (228, 228, 224),
    Color.BLACK: (30, 30, 34),
    Color.GRAY: (108, 108, 112),
    Color.SILVER: (172, 174, 180),
    Color.RED: (185, 32, 30),
    Color.BLUE: (32, 68, 175),
    Color.DARK_RED: (105, 20, 24),
    Color.YELLOW: (220, 190, 45),
}


@dataclass(frozen=True)
class TruthObject:
    label: ObjectClass
    centroid: tuple[float, float]  # world metres
    length_m: float
    color: Color | None = None


@dataclass(frozen=True)
class SyntheticFrame:
    frame: NDArray[np.uint8]
    header: ObservationHeader
    truth: tuple[TruthObject, ...]


def _jitter(rgb: tuple[int, int, int], rng: np.random.Generator, amount: float = 10.0) -> tuple[int, int, int]:
    c = np.clip(np.array(rgb) * rng.uniform(0.9, 1.08) + rng.normal(0, amount / 3, 3), 0, 255)
    return (int(c[0]), int(c[1]), int(c[2]))


def _rect(
    img: NDArray[np.uint8], cx: float, cy: float, length: float, width: float, angle: float, color: tuple[int, int, int]
) -> NDArray[np.float64]:
    box = cv2.boxPoints(((cx, cy), (length, width), math.degrees(angle)))
    cv2.fillConvexPoly(img, np.round(box * 16).astype(np.int32), color, lineType=cv2.LINE_AA, shift=4)
    return np.asarray(box, dtype=np.float64)


def make_frame(
    seed: int, *, step: int = 0, episode_id: str = "synthetic", altitude: float = 50.0, size: int = 512
) -> SyntheticFrame:
    """One deterministic frame of a small scene seen from ``altitude`` metres, north up."""
    rng = np.random.default_rng(seed)
    pose = Pose4D(float(rng.uniform(-200, 200)), float(rng.uniform(-200, 200)), 10.0 + altitude, math.pi / 2)
    header = ObservationHeader(episode_id=episode_id, step=step, pose=pose, ground_level=10.0, image_size=size)
    px = size / (2.0 * altitude)  # pixels per metre
    grass = np.array(_jitter((78, 118, 56), rng), dtype=np.float32)
    noise = cv2.GaussianBlur(rng.normal(0, 1, (size, size)).astype(np.float32), (0, 0), 2.5) * 18
    img = np.clip(grass[None, None, :] + noise[..., None], 0, 255).astype(np.uint8)
    truth: list[TruthObject] = []

    def world(col: float, row: float) -> tuple[float, float]:
        x, y = image_to_world(row, col, pose, header.ground_level, size)
        return float(x), float(y)

    asphalt = _jitter((88, 88, 90), rng, 4)
    road_y = rng.uniform(0.15, 0.3) * size
    cv2.rectangle(img, (0, int(road_y)), (size - 1, int(road_y + 9 * px)), asphalt, -1)
    lot = (int(0.08 * size), int(0.45 * size), int(0.62 * size), int(0.92 * size))
    cv2.rectangle(img, lot[:2], lot[2:], _jitter((92, 92, 94), rng, 4), -1)
    colours = list(_PAINT)
    for r, row_y in enumerate((lot[1] + 4 * px, lot[1] + 15 * px)):
        for k in range(int((lot[2] - lot[0] - 2 * px) // (2.6 * px))):
            cx = lot[0] + px * (1.3 + 2.6 * k) + px
            cv2.line(
                img,
                (int(cx - 1.3 * px), int(row_y - 2.5 * px)),
                (int(cx - 1.3 * px), int(row_y + 2.5 * px)),
                (200, 200, 196),
                1,
            )
            if rng.random() > 0.7:
                continue
            van = r == 1 and k == 2
            length, width = (6.0, 2.1) if van else (rng.uniform(4.0, 4.9), rng.uniform(1.7, 1.95))
            colour = Color.WHITE if van else colours[int(rng.integers(len(colours)))]
            cy = row_y + rng.uniform(-0.2, 0.2) * px
            angle = math.pi / 2 + rng.uniform(-0.05, 0.05)
            shadow = tuple(int(v * 0.55) for v in asphalt)
            _rect(img, cx + 0.5 * px, cy + 0.5 * px, length * px, width * px, angle, shadow)  # type: ignore[arg-type]
            _rect(img, cx, cy, length * px, width * px, angle, _jitter(_PAINT[colour], rng, 8))
            cls = ObjectClass.VAN_TRUCK if van else ObjectClass.CAR
            truth.append(TruthObject(cls, world(cx, cy), length, colour))
    for _ in range(2):
        w, h = rng.uniform(12, 20) * px, rng.uniform(10, 16) * px
        cx, cy = rng.uniform(0.7, 0.9) * size, rng.uniform(0.35, 0.85) * size
        roof = _jitter((140, 82, 62), rng, 6)
        _rect(img, cx + 2 * px, cy + 2 * px, w, h, 0.0, (40, 60, 35))
        _rect(img, cx, cy, w, h, 0.0, roof)
        truth.append(TruthObject(ObjectClass.BUILDING, world(cx, cy), max(w, h) / px))
    for _ in range(4):
        cx, cy, rad = rng.uniform(0.05, 0.95) * size, rng.uniform(0.02, 0.12) * size, rng.uniform(2.5, 4) * px
        cv2.circle(img, (int(cx), int(cy)), int(rad), (34, 62, 28), -1, lineType=cv2.LINE_AA)
        truth.append(TruthObject(ObjectClass.TREE_VEGETATION, world(cx, cy), 2 * rad / px))
    img = np.clip(img.astype(np.int16) + rng.normal(0, 4, img.shape).astype(np.int16), 0, 255).astype(np.uint8)
    return SyntheticFrame(img, header, tuple(truth))
