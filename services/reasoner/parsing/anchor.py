"""Which landmark anchors the target (the primary landmark), the cue before it, and which landmark
each relation is said of."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from services.reasoner.opchain import LandmarkRole, Role
from services.reasoner.parsing.lexicon import DETERMINERS
from services.reasoner.parsing.relations import cue_before, side_before
from services.reasoner.parsing.roles import ROLE_RELATIONS
from services.reasoner.parsing.scope import Scope
from shared.schemas.vocab import Relation

#: Words before a road's name that put the target on it ("going into X": the road counted along).
_ON_A_ROAD = frozenset({"on", "along", "off", "onto", "down", "into"})


def primary_landmark(scope: Scope, names: Sequence[str], roles: dict[str, LandmarkRole]) -> str | None:
    """The landmark that anchors the target: non-road over road; the road the target is *on*
    over one a route starts *from* ("From Cliveden Road heading down Teddington Grove ...") or a
    count starts from ("the 6th house on X from the corner with Y"); a landmark the target is
    across from, next to, in front of, behind or on a side of; the owner of the parking lot the
    target is in; else the first mentioned."""
    best: tuple[float, int, str] | None = None
    for order, name in enumerate(names):
        m = scope.mention(name)
        road = scope.is_road(name)
        score = 0.0 if road else 2.0
        before = _before_skipping_dets(scope.words, m.start, 4)
        if before[-1:] == ["from"] and before[-2:-1] not in (["across"], ["away"], ["street"], ["road"]):
            score -= 3.0
        if road and before[-1:] and before[-1] in _ON_A_ROAD:
            score += 0.5
        if "lot" in before[-3:] or "parking" in before[-3:]:
            score += 1.5
        score += _role_score(roles.get(name), before, road)
        key = (score, -order, name)
        if best is None or key[:2] > best[:2]:
            best = key
    return best[2] if best is not None else None


def primary_cues(scope: Scope, primary: str | None) -> tuple[Relation | None, str | None]:
    """The relation cue and the side word in front of the primary landmark's first mention."""
    if primary is None:
        return None, None
    m = scope.mention(primary)
    a, _ = scope.sentence(m.start)
    return cue_before(scope.words, m.start, a), side_before(scope.words, m.start, a)


def relation_anchors(roles: Iterable[LandmarkRole]) -> dict[Relation, str]:
    """Each relation tag → the first landmark the text says it of (by the landmark's roles)."""
    out: dict[Relation, str] = {}
    for r in sorted(roles, key=lambda r: r.first):
        for role in r.roles:
            rel = ROLE_RELATIONS.get(role)
            if rel is not None:
                out.setdefault(rel, r.name)
    return out


def _role_score(role: LandmarkRole | None, before: Sequence[str], road: bool) -> float:
    """How much a landmark's roles make it the anchor: a place the target is across from, next to, in
    front of, behind or on a side of (+1; a road so named stays behind the road the target is on);
    the second road of "the corner with X" (−1) and what a count starts from (−2) are references."""
    if role is None:
        return 0.0
    score = 0.0
    relational = role.roles & {Role.ACROSS, Role.NEXT_TO, Role.IN_FRONT, Role.BEHIND, Role.BETWEEN} or role.has(
        Role.SIDE
    )
    if relational and not road:
        score += 1.0
    if role.has(Role.CORNER) and before[-1:] == ["with"]:
        score -= 1.0
    if role.has(Role.FROM) and role.has(Role.CORNER) and not role.has(Role.ON):
        score -= 2.0
    if role.has(Role.SEEN):
        score -= 4.0  # "…, across is X": X is seen from the target, a check rather than the anchor
    return score


def _before_skipping_dets(words: Sequence[str], index: int, n: int) -> list[str]:
    """Up to ``n`` words before ``index``, determiners in front of the mention skipped."""
    j = index
    while j > 0 and words[j - 1] in DETERMINERS:
        j -= 1
    return list(words[max(0, j - n) : j])
