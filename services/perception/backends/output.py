"""Canvas objects → :class:`Detection` messages, for all objects of a frame at once.

Every object arrives as an upright polygon on the canvas with its size, long axis and colour
sample points. Points go canvas → frame pixels (the canvas affine) → world (one call of
``shared.geometry.image_to_world`` for every point of the frame); colours are sampled from the
full-resolution frame, normalised by the frame's grey-world gains (:func:`colors.grey_world_gains`)
and named in one batch (:func:`colors.name_samples`), embeddings likewise (:func:`features.embed_batch`).

Detections are built with ``model_construct``: every field is computed here from finite arrays
and clipped to its declared range, and validating a hundred objects a frame would cost more than
finding them. The batch a worker sends is validated where it is received.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from services.perception.backends.canvas import Canvas
from services.perception.colors import grey_world_gains, name_samples
from services.perception.features import embed_batch
from services.perception.projection import FrameGeometry
from shared.geometry import Point2D
from shared.schemas.detection import Detection
from shared.schemas.vocab import ObjectClass

FloatArray = NDArray[np.float64]
SAMPLES = 48  # colour samples per object


@dataclass(frozen=True)
class CanvasObject:
    """One object in canvas pixel-centre coordinates."""

    label: ObjectClass
    score: float
    polygon: FloatArray  # K×2 (x, y)
    cx: float
    cy: float
    area_px: float
    length_px: float
    width_px: float
    horizontal: bool  # long side along the canvas x axis
    samples: FloatArray  # SAMPLES×2 canvas points where its colour is read
    extent: float  # area / bounding rectangle
    light: float = 1.0  # illumination of the ground it stands on (< 1 in shade): colours are divided by it


@lru_cache(maxsize=16)
def _unit_grid(nx: int, ny: int) -> FloatArray:
    ux = np.linspace(-1.0, 1.0, nx) if nx > 1 else np.zeros(1)
    uy = np.linspace(-1.0, 1.0, ny) if ny > 1 else np.zeros(1)
    gx, gy = np.meshgrid(ux, uy)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def grid_samples(cx: float, cy: float, half_x: float, half_y: float, nx: int, ny: int) -> FloatArray:
    """An nx × ny grid of points spanning the box ±half_x, ±half_y around (cx, cy)."""
    return np.asarray(_unit_grid(nx, ny) * np.array([half_x, half_y]) + np.array([cx, cy]), dtype=np.float64)


def build_detections(
    frame: NDArray[np.uint8],
    canvas: Canvas,
    geom: FrameGeometry,
    objects: list[CanvasObject],
    phrases: dict[ObjectClass, str],
) -> list[Detection]:
    if not objects:
        return []
    n = frame.shape[0]
    g = canvas.gsd
    sizes = [len(o.polygon) for o in objects]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    k = len(objects)
    centres = np.array([[o.cx, o.cy] for o in objects])
    axes = np.array([[1.0, 0.0] if o.horizontal else [0.0, 1.0] for o in objects])
    pts = np.concatenate([o.polygon for o in objects] + [centres, centres + axes])
    fpts = canvas.frame_points(pts)
    wx, wy = geom.to_world(fpts[:, 0], fpts[:, 1])
    total = int(starts[-1])
    # colours from the full-resolution frame
    samples = np.concatenate([o.samples for o in objects])
    fs = np.rint(canvas.frame_points(samples)).astype(np.int64)
    fs = np.clip(fs, 0, n - 1)
    rgb = frame[fs[:, 1], fs[:, 0]].reshape(k, SAMPLES, 3)
    light = np.array([o.light for o in objects])
    if np.any(light < 1.0):
        rgb = np.clip(rgb / light[:, None, None], 0, 255).astype(np.uint8)
    naming = name_samples(rgb, grey_world_gains(frame))
    labels = [o.label for o in objects]
    length_m = np.array([o.length_px for o in objects]) * g
    width_m = np.array([o.width_px for o in objects]) * g
    extent = np.array([o.extent for o in objects])
    vectors = embed_batch(labels, naming.samples, naming.representative, length_m, width_m, extent)
    cwx, cwy = wx[total : total + k], wy[total : total + k]
    awx, awy = wx[total + k :] - cwx, wy[total + k :] - cwy
    out: list[Detection] = []
    for i, o in enumerate(objects):
        a, b = int(starts[i]), int(starts[i + 1])
        poly_px = fpts[a:b]
        heading = math.atan2(float(awy[i]), float(awx[i]))
        heading = (heading + math.pi / 2) % math.pi - math.pi / 2
        if heading >= math.pi / 2:  # float rounding at the wrap
            heading -= math.pi
        c0, r0 = poly_px.min(axis=0)
        c1, r1 = poly_px.max(axis=0)
        out.append(
            Detection.model_construct(
                label=o.label,
                phrase=phrases.get(o.label, o.label.value),
                score=float(round(min(max(o.score, 0.0), 1.0), 4)),
                box_px=[float(c0), float(r0), float(c1), float(r1)],
                mask_px=np.round(poly_px, 2).tolist(),
                world_polygon=list(map(Point2D, wx[a:b].tolist(), wy[a:b].tolist())),
                centroid=Point2D(float(cwx[i]), float(cwy[i])),
                color=naming.names[i],
                color_confidence=float(naming.confidence[i]),
                color_distribution=dict(naming.top[i]),
                embedding=vectors[i].tolist(),
                length_m=float(max(length_m[i], width_m[i])),
                width_m=float(min(length_m[i], width_m[i])),
                heading_rad=float(heading),
                area_m2=float(max(o.area_px * g * g, 1e-6)),
            )
        )
    return out
