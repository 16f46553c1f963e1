"""The feature embedding of a detection, for node merging in memory (cosine similarity).

Hand-made and deterministic, so every backend can emit the same kind of vector and merging works
across workers: class one-hot, a soft hue/lightness colour histogram (Hellinger-mapped, so cosine
compares distributions rather than being dominated by the largest bin), the representative colour,
and shape descriptors (log length and width, aspect, extent). The vector is L2-normalised.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from shared.schemas.vocab import ObjectClass

_CLASSES: tuple[ObjectClass, ...] = tuple(ObjectClass)
_HUE_BINS = 8
_LIGHT_BINS = 4
_CHROMA_FULL = 30.0  # a*b* chroma at which a pixel counts as fully chromatic
_W_CLASS, _W_HIST, _W_COLOR, _W_SHAPE = 0.5, 1.0, 0.6, 0.5
DIM = len(_CLASSES) + _HUE_BINS + _LIGHT_BINS + 3 + 4


def colour_histogram(lab: NDArray[np.float32]) -> NDArray[np.float64]:
    """Soft 8-hue + 4-lightness histogram of K×3 L*a*b* pixels, summing to 1."""
    hist = np.zeros(_HUE_BINS + _LIGHT_BINS, dtype=np.float64)
    if len(lab) == 0:
        return hist
    a, b = lab[:, 1].astype(np.float64), lab[:, 2].astype(np.float64)
    chroma_w = np.clip(np.hypot(a, b) / _CHROMA_FULL, 0.0, 1.0)
    hue_bin = ((np.arctan2(b, a) + math.pi) / (2 * math.pi) * _HUE_BINS).astype(np.int64) % _HUE_BINS
    light_bin = np.clip((lab[:, 0] / 100.0 * _LIGHT_BINS).astype(np.int64), 0, _LIGHT_BINS - 1)
    np.add.at(hist, hue_bin, chroma_w)
    np.add.at(hist, _HUE_BINS + light_bin, 1.0 - chroma_w)
    return np.asarray(hist / max(float(hist.sum()), 1e-9), dtype=np.float64)


def embed(
    label: ObjectClass,
    lab_pixels: NDArray[np.float32],
    representative: NDArray[np.float32],
    length_m: float,
    width_m: float,
    extent: float,
) -> tuple[float, ...]:
    """The normalised embedding of one object."""
    one_hot = np.zeros(len(_CLASSES))
    one_hot[_CLASSES.index(label)] = 1.0
    hist = np.sqrt(colour_histogram(lab_pixels))
    colour = np.asarray(representative, dtype=np.float64) / 100.0
    length, width = max(length_m, 1e-3), max(width_m, 1e-3)
    shape = np.array(
        [
            math.log1p(length) / math.log(100.0),
            math.log1p(width) / math.log(100.0),
            width / length,
            float(np.clip(extent, 0.0, 1.0)),
        ]
    )
    v = np.concatenate([_W_CLASS * one_hot, _W_HIST * hist, _W_COLOR * colour, _W_SHAPE * shape])
    v /= max(float(np.linalg.norm(v)), 1e-12)
    return tuple(round(float(x), 5) for x in v)
