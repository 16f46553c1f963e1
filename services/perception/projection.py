"""Pixel masks → world-referenced detections, through ``shared.geometry.image_to_world`` only.

Every backend ends here: a contour in full-resolution frame pixels (``[[col, row], ...]``), the
mask's pixel centroid and area become a :class:`Detection` with its world polygon, world centroid,
size and heading. Contour points of a mask processed at a reduced scale must already be mapped
back to full-resolution pixel centres (:func:`upscale_points`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from shared.geometry import Point2D, Pose4D, gsd, image_to_world
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import Color, ObjectClass

Points = NDArray[np.float64]  # K×2 (col, row) in full-resolution pixels


@dataclass(frozen=True, slots=True)
class FrameGeometry:
    """The camera of one frame: what the projection needs from its header."""

    pose: Pose4D
    ground_level: float
    size: int

    @classmethod
    def of(cls, header: ObservationHeader) -> FrameGeometry:
        return cls(Pose4D(*header.pose), header.ground_level, header.image_size)

    @property
    def gsd(self) -> float:
        """Metres per full-resolution pixel (2h/N)."""
        return gsd(self.pose.z - self.ground_level, self.size)

    def to_world(self, cols: Points | float, rows: Points | float) -> tuple[Points, Points]:
        x, y = image_to_world(np.asarray(rows), np.asarray(cols), self.pose, self.ground_level, self.size)
        return np.asarray(x), np.asarray(y)


def upscale_points(points: NDArray[np.float64] | NDArray[np.int32], factor: int) -> Points:
    """Pixel indices at 1/``factor`` resolution → full-resolution pixel centres."""
    return np.asarray(points, dtype=np.float64) * factor + (factor - 1) / 2.0


@dataclass(frozen=True, slots=True)
class Blob:
    """A segmented object before projection (full-resolution pixel units)."""

    label: ObjectClass
    score: float
    contour: Points  # outer contour, (col, row)
    centroid: tuple[float, float]  # (col, row) of the mask's area centroid
    area_px: float
    color: Color | None = None
    color_confidence: float = 0.0
    color_top: tuple[tuple[Color, float], ...] = ()  # likeliest colour names with their probabilities
    embedding: tuple[float, ...] = ()
    phrase: str = ""


def rect_size(contour: Points) -> tuple[float, float, float]:
    """(long side, short side, angle of the long side in image radians, col→right row→down)."""
    (_, _), (w, h), angle = cv2.minAreaRect(contour.astype(np.float32))
    theta = math.radians(angle)
    if w < h:
        w, h = h, w
        theta += math.pi / 2
    # a contour through boundary pixel centres is one pixel short of the mask's extent
    return float(w) + 1.0, float(h) + 1.0, theta


def to_detection(blob: Blob, geom: FrameGeometry, *, phrase: str | None = None) -> Detection | None:
    """Project one blob; None when its contour is degenerate (fewer than 3 distinct points)."""
    pts = blob.contour
    if len(pts) < 3:
        return None
    xs, ys = geom.to_world(pts[:, 0], pts[:, 1])
    polygon = [Point2D(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]
    if len(set(polygon)) < 3:
        return None
    cx, cy = geom.to_world(blob.centroid[0], blob.centroid[1])
    g = geom.gsd
    long_px, short_px, theta = rect_size(pts)
    # long-side direction in the image (col, row) → world, through the projection itself
    x0, y0 = geom.to_world(0.0, 0.0)
    x1, y1 = geom.to_world(math.cos(theta), math.sin(theta))
    heading = math.atan2(float(y1 - y0), float(x1 - x0))
    heading = (heading + math.pi / 2) % math.pi - math.pi / 2  # an undirected axis in [−π/2, π/2)
    c0, r0 = pts.min(axis=0)
    c1, r1 = pts.max(axis=0)
    return Detection(
        label=blob.label,
        phrase=blob.phrase if phrase is None else phrase,
        score=round(min(max(blob.score, 0.0), 1.0), 4),
        box_px=[float(c0) - 0.5, float(r0) - 0.5, float(c1) + 0.5, float(r1) + 0.5],
        mask_px=[[round(float(c), 2), round(float(r), 2)] for c, r in pts],
        world_polygon=polygon,
        centroid=Point2D(float(cx), float(cy)),
        color=blob.color,
        color_confidence=round(blob.color_confidence, 4),
        color_distribution=dict(blob.color_top),
        embedding=list(blob.embedding),
        length_m=long_px * g,
        width_m=short_px * g,
        heading_rad=heading,
        area_m2=blob.area_px * g * g,
    )
