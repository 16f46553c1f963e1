"""Incremental node merging (paper §4.3, appendix): one detection → an existing node or a new one.

The paper's score S = (1−γ)·exp(−d²/σ²) + γ·cos(e_i, e_j) > ρ (γ 0.95, ρ 0.8, σ 10 m) is almost
all semantics: two identical cars side by side score ≈ 0.99 and the reference code merged them
(the paper's failure case 5). Here a pair is only *scored* when it passes a spatial gate — same
class, and the footprints overlap by a fraction of the smaller one or the centroids are closer than
half the shorter object's length — and every frame's detections are assigned one-to-one, best score
first, so two cars seen in one frame are never one node. Conversely, a compact sighting that covers
most of an existing node's footprint is that node even when its colour or embedding disagrees (two
cars cannot stand in one place; the colour is then settled by the majority vote over sightings).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from services.memory.hsg.colors import related
from services.memory.hsg.nodes import ObjectNode, Outline, as_outline, axis_angle, make_polygon, rect_dims
from shared.schemas.detection import Detection
from shared.schemas.vocab import Color, ObjectClass
from shared.settings.memory import MergeParams


@dataclass(frozen=True, slots=True)
class MergeConfig:
    gamma: float = 0.95
    rho: float = 0.8
    sigma_m: float = 10.0
    gate: MergeParams = field(default_factory=MergeParams)


@dataclass(slots=True)
class Sighting:
    """A detection prepared for merging (geometry built once)."""

    index: int
    object_class: ObjectClass
    centroid: tuple[float, float]
    outline: Outline
    geom: shapely.Polygon
    area: float
    radius: float
    length: float
    width: float
    heading: float
    color: Color | None
    color_confidence: float
    embedding: NDArray[np.float64] | None
    score: float
    phrase: str
    #: the detector's likeliest colours with their probabilities (empty when it sent none)
    color_dist: tuple[tuple[Color, float], ...] = ()

    @classmethod
    def of(cls, det: Detection, index: int) -> Sighting:
        outline = as_outline(det.world_polygon)
        geom = make_polygon(outline)
        cx, cy = float(det.centroid.x), float(det.centroid.y)
        d = outline - np.array([cx, cy])
        if det.length_m > 0 and det.width_m > 0:
            length, width, heading = det.length_m, det.width_m, axis_angle(det.heading_rad)
        else:
            length, width, heading = rect_dims(outline)
        emb = None
        if det.embedding:
            v = np.asarray(det.embedding, dtype=np.float64)
            n = float(np.linalg.norm(v))
            emb = v / n if n > 0 else None
        return cls(
            index=index,
            object_class=det.label,
            centroid=(cx, cy),
            outline=outline,
            geom=geom,
            area=float(geom.area),
            radius=float(np.sqrt((d * d).sum(axis=1)).max()),
            length=float(length),
            width=float(width),
            heading=float(heading),
            color=det.color,
            color_confidence=float(det.color_confidence),
            embedding=emb,
            score=float(det.score),
            phrase=det.phrase,
            color_dist=color_distribution(det),
        )


def color_distribution(det: Detection) -> tuple[tuple[Color, float], ...]:
    """The detection's top-k colour distribution (``Detection.color_distribution``, colour → probability,
    likeliest first) as (colour, probability) pairs; ``()`` when the producer sent none."""
    return tuple((c, float(p)) for c, p in det.color_distribution.items())


def semantic_similarity(s: Sighting, node: ObjectNode, cfg: MergeConfig) -> float:
    """Cosine of the embeddings; without a pair of comparable embeddings, colour agreement."""
    e = node.embedding()
    if s.embedding is not None and e is not None and e.shape == s.embedding.shape:
        return float(np.dot(s.embedding, e))
    nc = node.color
    if s.color is None or nc is None or s.color is nc:
        return cfg.gate.colour_same
    if related(s.color, nc):
        return cfg.gate.colour_related
    return cfg.gate.colour_different


def merge_score(d2: float, semantic: float, cfg: MergeConfig) -> float:
    """S = (1−γ)·exp(−d²/σ²) + γ·semantic."""
    return (1.0 - cfg.gamma) * math.exp(-d2 / (cfg.sigma_m * cfg.sigma_m)) + cfg.gamma * semantic


def overlap(s: Sighting, node: ObjectNode) -> float:
    """Intersection area over the smaller footprint."""
    smaller = min(s.area, node.area)
    if smaller <= 0:
        return 0.0
    return float(shapely.area(shapely.intersection(s.geom, node.geom))) / smaller


def passes_gate(s: Sighting, node: ObjectNode, dist: float, cfg: MergeConfig) -> bool:
    """Same class and (centroids within half the shorter length, or footprints overlapping enough)."""
    if s.object_class is not node.object_class:
        return False
    shorter = min(s.length, node.length) if node.length > 0 else s.length
    if dist < cfg.gate.half_length_factor * shorter:
        return True
    if dist > s.radius + node.radius:
        return False
    return overlap(s, node) >= cfg.gate.min_overlap


def excludes(s: Sighting, node: ObjectNode, cfg: MergeConfig) -> bool:
    """Two compact objects cannot share most of a footprint: such a pair is one object whatever S says."""
    return node.compact and overlap(s, node) >= cfg.gate.exclusive_overlap


CandidateFn = Callable[[Sighting], Iterable[tuple[ObjectNode, float]]]


def assign(sightings: Sequence[Sighting], candidates: CandidateFn, cfg: MergeConfig) -> list[str | None]:
    """Node id (merge) or None (new node) per sighting: greedy one-to-one by score, then id order."""
    pairs: list[tuple[float, int, str, int]] = []
    for s in sightings:
        for node, dist in candidates(s):
            if not passes_gate(s, node, dist, cfg):
                continue
            score = merge_score(dist * dist, semantic_similarity(s, node, cfg), cfg)
            if score > cfg.rho:
                pairs.append((-score, node.seq, node.id, s.index))
            elif excludes(s, node, cfg):
                pairs.append((-score + 1.0, node.seq, node.id, s.index))  # after every scored match
    pairs.sort()
    out: list[str | None] = [None] * len(sightings)
    used: set[str] = set()
    pos = {s.index: i for i, s in enumerate(sightings)}
    for _, _, node_id, idx in pairs:
        i = pos[idx]
        if out[i] is None and node_id not in used:
            out[i] = node_id
            used.add(node_id)
    return out
