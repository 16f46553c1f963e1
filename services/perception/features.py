"""The feature embedding of a detection, for node merging in memory (cosine similarity).

Hand-made and deterministic, so every backend can emit the same kind of vector and merging works
across workers: class one-hot, a soft hue/lightness colour histogram (Hellinger-mapped, so cosine
compares distributions rather than being dominated by the largest bin), the representative colour,
and shape descriptors (log length and width, aspect, extent). The vector is L2-normalised.

:func:`embed_batch` computes K vectors at once from K×S colour samples; :func:`embed` is the
one-object form (same numbers).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from shared.schemas.vocab import ObjectClass

_CLASSES: tuple[ObjectClass, ...] = tuple(ObjectClass)
_CLASS_INDEX = {c: i for i, c in enumerate(_CLASSES)}
_HUE_BINS = 8
_LIGHT_BINS = 4
_CHROMA_FULL = 30.0  # a*b* chroma at which a pixel counts as fully chromatic
_W_CLASS, _W_HIST, _W_COLOR, _W_SHAPE = 0.5, 1.0, 0.6, 0.5
DIM = len(_CLASSES) + _HUE_BINS + _LIGHT_BINS + 3 + 4


def colour_histogram_batch(lab: NDArray[np.float32]) -> NDArray[np.float64]:
    """Soft 8-hue + 4-lightness histograms of K×S×3 L*a*b* samples, each summing to 1 (K×12)."""
    k, s, _ = lab.shape
    if s == 0:
        return np.zeros((k, _HUE_BINS + _LIGHT_BINS), dtype=np.float64)
    a, b = lab[..., 1].astype(np.float64), lab[..., 2].astype(np.float64)
    chroma_w = np.clip(np.hypot(a, b) / _CHROMA_FULL, 0.0, 1.0)
    hue_bin = ((np.arctan2(b, a) + math.pi) / (2 * math.pi) * _HUE_BINS).astype(np.int64) % _HUE_BINS
    light_bin = _HUE_BINS + np.clip((lab[..., 0] / 100.0 * _LIGHT_BINS).astype(np.int64), 0, _LIGHT_BINS - 1)
    nb = _HUE_BINS + _LIGHT_BINS
    base = (np.arange(k) * nb)[:, None]
    idx = np.concatenate([(base + hue_bin).ravel(), (base + light_bin).ravel()])
    weights = np.concatenate([chroma_w.ravel(), (1.0 - chroma_w).ravel()])
    hist = np.bincount(idx, weights=weights, minlength=k * nb).reshape(k, nb)
    return np.asarray(hist / np.maximum(hist.sum(axis=1, keepdims=True), 1e-9), dtype=np.float64)


def colour_histogram(lab: NDArray[np.float32]) -> NDArray[np.float64]:
    """Soft 8-hue + 4-lightness histogram of K×3 L*a*b* pixels, summing to 1."""
    return np.asarray(colour_histogram_batch(np.asarray(lab, dtype=np.float32)[None, :, :])[0], dtype=np.float64)


def embed_batch(
    labels: Sequence[ObjectClass],
    lab_samples: NDArray[np.float32],
    representative: NDArray[np.float32],
    length_m: NDArray[np.float64],
    width_m: NDArray[np.float64],
    extent: NDArray[np.float64],
) -> NDArray[np.float64]:
    """K normalised embeddings (K×DIM) from K×S L*a*b* samples and per-object shape figures."""
    k = len(labels)
    one_hot = np.zeros((k, len(_CLASSES)))
    one_hot[np.arange(k), [_CLASS_INDEX[c] for c in labels]] = 1.0
    hist = np.sqrt(colour_histogram_batch(lab_samples))
    colour = np.asarray(representative, dtype=np.float64) / 100.0
    length = np.maximum(np.asarray(length_m, dtype=np.float64), 1e-3)
    width = np.maximum(np.asarray(width_m, dtype=np.float64), 1e-3)
    shape = np.stack(
        [
            np.log1p(length) / math.log(100.0),
            np.log1p(width) / math.log(100.0),
            width / length,
            np.clip(np.asarray(extent, dtype=np.float64), 0.0, 1.0),
        ],
        axis=1,
    )
    v = np.concatenate([_W_CLASS * one_hot, _W_HIST * hist, _W_COLOR * colour, _W_SHAPE * shape], axis=1)
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
    return np.asarray(np.round(v, 5), dtype=np.float64)


def embed(
    label: ObjectClass,
    lab_pixels: NDArray[np.float32],
    representative: NDArray[np.float32],
    length_m: float,
    width_m: float,
    extent: float,
) -> tuple[float, ...]:
    """The normalised embedding of one object."""
    v = embed_batch(
        [label],
        np.asarray(lab_pixels, dtype=np.float32)[None, :, :],
        np.asarray(representative, dtype=np.float32)[None, :],
        np.array([length_m]),
        np.array([width_m]),
        np.array([extent]),
    )[0]
    return tuple(float(x) for x in v)
