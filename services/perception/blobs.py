"""A binary mask (or a crop of one) → a :class:`Blob`: contour, centroid, area, colour, embedding.

Shared by every backend so that colour names and embeddings mean the same thing whichever backend
produced them. Masks may come at a reduced ``scale`` (1 pixel = ``scale`` full-resolution pixels)
and as a crop at ``offset`` (col, row) in that reduced image; everything returned is in
full-resolution pixel units.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import i32
from services.perception.colors import FrameTone, name_pixels, rgb_to_lab
from services.perception.features import embed
from services.perception.projection import Blob, rect_size, upscale_points
from shared.schemas.vocab import ObjectClass

Mask = NDArray[np.uint8]  # 0/255 or 0/1
MAX_POLYGON_POINTS = 256


def _largest_contour(mask: Mask) -> NDArray[np.int32] | None:
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    return i32(max(contours, key=cv2.contourArea).reshape(-1, 2))


def _simplify(contour: NDArray[np.int32], epsilon: float, max_points: int) -> NDArray[np.int32]:
    """Douglas–Peucker, coarser until at most ``max_points`` remain (ragged masks stay bounded)."""
    out = contour
    eps = epsilon
    while len(out) > 8 and (eps > 0 or len(out) > max_points):
        approx = i32(cv2.approxPolyDP(contour.reshape(-1, 1, 2), max(eps, 0.5), True)).reshape(-1, 2)
        if len(approx) >= 3:
            out = approx
        if len(out) <= max_points:
            break
        eps = max(eps, 0.5) * 2.0
    if len(out) > max_points:  # pathological: the hull is always small enough in practice
        out = i32(cv2.convexHull(out.reshape(-1, 1, 2))).reshape(-1, 2)
    return out


def blob_from_mask(
    mask: Mask,
    rgb: NDArray[np.uint8],
    label: ObjectClass,
    score: float,
    *,
    gsd: float,
    offset: tuple[int, int] = (0, 0),
    scale: int = 1,
    simplify_px: float = 0.0,
    phrase: str = "",
    max_colour_pixels: int = 600,
    max_points: int = MAX_POLYGON_POINTS,
    gains: NDArray[np.float64] | None = None,
    tone: FrameTone | None = None,
) -> Blob | None:
    """Describe the mask; ``rgb`` is the image region under ``mask`` at the same scale.

    ``gsd`` is metres per full-resolution pixel (the embedding's sizes are in metres); ``gains``
    are the frame's grey-world gains (:func:`colors.grey_world_gains`) and ``tone`` its lightness
    anchors (:func:`colors.frame_tone`), None to read colours as they are.
    """
    contour = _largest_contour(mask)
    if contour is None or len(contour) < 3:
        return None
    contour = _simplify(contour, simplify_px, max_points)
    m = cv2.moments(mask, binaryImage=True)
    if m["m00"] <= 0:
        return None
    ox, oy = offset
    centroid = upscale_points(np.array([[m["m10"] / m["m00"] + ox, m["m01"] / m["m00"] + oy]]), scale)[0]
    contour_full = upscale_points(contour + np.array([ox, oy]), scale)
    area_px = float(m["m00"]) * scale * scale
    pixels = rgb[mask > 0]
    if len(pixels) > max_colour_pixels:  # a fixed stride keeps the result deterministic
        pixels = pixels[:: len(pixels) // max_colour_pixels + 1]
    naming = name_pixels(pixels, gains, tone)
    long_px, short_px, _ = rect_size(contour_full)
    extent = area_px / max(long_px * short_px, 1e-6)
    rep = naming.representative[0] if naming else np.zeros(3, np.float32)
    samples = naming.samples[0] if naming else rgb_to_lab(pixels)
    vector = embed(label, samples, rep, long_px * gsd, short_px * gsd, extent)
    return Blob(
        label=label,
        score=score,
        contour=contour_full,
        centroid=(float(centroid[0]), float(centroid[1])),
        area_px=area_px,
        color=naming.names[0] if naming else None,
        color_confidence=float(naming.confidence[0]) if naming else 0.0,
        color_top=naming.top[0] if naming else (),
        embedding=vector,
        phrase=phrase,
    )
