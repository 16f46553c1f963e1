"""Typo-tolerant landmark lookup by name (rapidfuzz WRatio over normalised names).

The reference always returned the Levenshtein-closest landmark, however poor; here a match must
score at least ``cutoff`` (0–100) and every landmark tied with the best is returned (duplicate names
in the priors are all candidates, not only the largest).
"""

from __future__ import annotations

from rapidfuzz import fuzz, process
from rapidfuzz.utils import default_process

from services.memory.hsg.nodes import LandmarkNode

STRICT_CUTOFF = 85.0
RELAXED_CUTOFF = 60.0
UAV_NAMES = frozenset({"uav", "drone", "me", "self", "current position", "current_position"})


def normalise(name: str) -> str:
    return str(default_process(name))


def match_landmarks(name: str, landmarks: list[LandmarkNode], cutoff: float = STRICT_CUTOFF) -> list[LandmarkNode]:
    """Landmarks whose name matches ``name``: exact (normalised) matches, else the best fuzzy ones."""
    q = normalise(name)
    if not q or not landmarks:
        return []
    names = [normalise(lm.landmark_name) for lm in landmarks]
    exact = [lm for lm, n in zip(landmarks, names, strict=True) if n == q]
    if exact:
        return exact
    hits = process.extract(q, names, scorer=fuzz.WRatio, processor=None, limit=None, score_cutoff=cutoff)
    if not hits:
        return []
    best = max(score for _, score, _ in hits)
    return [landmarks[i] for _, score, i in sorted(hits, key=lambda h: h[2]) if score >= best - 1e-6]


def is_uav(name: str) -> bool:
    return name.strip().lower() in UAV_NAMES
