"""Canvas objects → :class:`Detection` messages, for all objects of a frame at once.

Every object arrives as an upright polygon on the canvas with its size, long axis and colour
sample points. Points go canvas → frame pixels (the canvas affine) → world (one call of
``shared.geometry.image_to_world`` for every point of the frame); colours are sampled from the
full-resolution frame, normalised by the frame's grey-world gains (:func:`colors.grey_world_gains`)
and lightness anchors (:func:`colors.frame_tone`) and named in one batch (:func:`colors.name_samples`),
embeddings likewise (:func:`features.embed_batch`).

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
from services.perception.colors import BODY_LIGHTNESS_QUANTILE, frame_tone, grey_world_gains, name_samples
from services.perception.features import embed_batch
from services.perception.projection import FrameGeometry
from shared.geometry import Point2D
from shared.schemas.detection import Detection
from shared.schemas.vocab import ObjectClass

FloatArray = NDArray[np.float64]
SAMPLES = 48  # colour samples per object
#: objects whose colour is read from their lit upper part (:data:`colors.BODY_LIGHTNESS_QUANTILE`)
_BODIES = frozenset({ObjectClass.CAR, ObjectClass.VAN_TRUCK})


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


def grid_samples_batch(
    cx: FloatArray, cy: FloatArray, half_x: FloatArray, half_y: FloatArray, nx: int, ny: int
) -> FloatArray:
    """K×(nx·ny)×2: :func:`grid_samples` of K boxes at once."""
    unit = _unit_grid(nx, ny)[None, :, :]
    scale = np.stack([half_x, half_y], axis=1)[:, None, :]
    return np.asarray(unit * scale + np.stack([cx, cy], axis=1)[:, None, :], dtype=np.float64)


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
    gains = grey_world_gains(frame)
    bodies = np.array([o.label in _BODIES for o in objects])
    naming = name_samples(rgb, gains, frame_tone(frame, gains), np.where(bodies, BODY_LIGHTNESS_QUANTILE, 0.5))
    labels = [o.label for o in objects]
    length_m = np.array([o.length_px for o in objects]) * g
    width_m = np.array([o.width_px for o in objects]) * g
    extent = np.array([o.extent for o in objects])
    vectors = embed_batch(labels, naming.samples, naming.representative, length_m, width_m, extent)
    cwx, cwy = wx[total : total + k], wy[total : total + k]
    awx, awy = wx[total + k :] - cwx, wy[total + k :] - cwy
    # every per-object figure as one array op over all objects; the loop only slices lists
    heading = (np.arctan2(awy, awx) + math.pi / 2) % math.pi - math.pi / 2
    heading = np.where(heading >= math.pi / 2, heading - math.pi, heading)  # float rounding at the wrap
    first = starts[:-1].astype(np.intp)
    lo, hi = np.minimum.reduceat(fpts[:total], first, axis=0), np.maximum.reduceat(fpts[:total], first, axis=0)
    boxes = np.concatenate([lo, hi], axis=1).tolist()
    mask_px = np.round(fpts[:total], 2).tolist()
    wxl, wyl = wx[:total].tolist(), wy[:total].tolist()
    scores = np.round(np.clip([o.score for o in objects], 0.0, 1.0), 4).tolist()
    long_m, short_m = np.maximum(length_m, width_m).tolist(), np.minimum(length_m, width_m).tolist()
    area_m2 = np.maximum(np.array([o.area_px for o in objects]) * g * g, 1e-6).tolist()
    conf = naming.confidence.tolist()
    vec = vectors.tolist()
    head, cxl, cyl = heading.tolist(), cwx.tolist(), cwy.tolist()
    bounds = starts.tolist()
    out: list[Detection] = []
    for i, o in enumerate(objects):
        a, b = bounds[i], bounds[i + 1]
        out.append(
            Detection.model_construct(
                label=o.label,
                phrase=phrases.get(o.label, o.label.value),
                score=scores[i],
                box_px=boxes[i],
                mask_px=mask_px[a:b],
                world_polygon=list(map(Point2D, wxl[a:b], wyl[a:b])),
                centroid=Point2D(cxl[i], cyl[i]),
                color=naming.names[i],
                color_confidence=conf[i],
                color_distribution=dict(naming.top[i]),
                embedding=vec[i],
                length_m=long_m[i],
                width_m=short_m[i],
                heading_rad=head[i],
                area_m2=area_m2[i],
            )
        )
    return out
