"""Which side of a road the target is on, however the side is tied to the road.

A side phrase ("the left side", "the south", "the right-hand side", "the left lane") says which side
of a carriageway when it is tied to a road: through "of" ("the left side of the road named X"),
through the locative that names the road ("on the left along X", "the right lane of X"), after the
road ("along X Road on the right side"), or by "the road" / "the street" standing for the road just
named ("…at the end of X. It is on the right side of the road"). A side phrase followed by "of" and
something that is not a road ("to the left of the blue car") belongs to that thing, not the road.

Sides come back as compass words: the annotators looked at a north-up view, so "left" is west
(see :mod:`.relations`).
"""

from __future__ import annotations

from collections.abc import Sequence

from services.reasoner.parsing.lexicon import COMPASS_SIDES, ROAD_NAME_ENDINGS
from services.reasoner.parsing.relations import side_before

#: What a side word heads: "the left side", "the right-hand side", "the left lane", "the north verge".
_SIDE_HEADS = frozenset({"side", "hand", "-", "lane", "verge", "pavement", "sidewalk", "half", "edge"})
_DETS = frozenset({"the", "a", "its", "this", "that"})
_LINKS = frozenset({"along", "on", "down", "of", "off", "by"})
#: A stretch of a road ("the left of the big bulge curve of X" is the left of X there); not "end",
#: which says where along the road, not which side.
ROAD_PARTS = frozenset({"curve", "bend", "bulge", "loop", "stretch", "section", "part", "length", "arc", "crescent"})
_NAMING = frozenset({"named", "called"})
#: Words that end the object of a "with" before a road's name: a clause boundary, a verb, or a
#: locative that names the road itself.
_NOT_WITH_OBJECT = frozenset(
    {".", ";", "is", "are", "was", "it", "along", "on", "down", "off", "by", "near", "in", "at"}
)
_CLAUSE_END = frozenset({".", ";", ",", "and", "but", "with", "which", "that", "where"})


def _side_phrase_back(words: Sequence[str], j: int, floor: int) -> str | None:
    """A side phrase ending just before ``j`` ("… on the left side", "the right lane")."""
    k = j
    while k > floor and words[k - 1] in _SIDE_HEADS:
        k -= 1
    if k <= floor or words[k - 1] not in COMPASS_SIDES:
        return None
    if k - 1 > floor and words[k - 2] not in (*_DETS, "on", "at", "to", "from"):
        return None  # "the left building along X" is a building, not a side
    return COMPASS_SIDES[words[k - 1]]


def _road_phrase_start(words: Sequence[str], start: int, floor: int) -> int:
    """Where the phrase a road's name heads starts: "the road named X" → at "the"."""
    j = start
    while j > floor and words[j - 1] in _DETS:
        j -= 1
    if j - 2 >= floor and words[j - 1] in _NAMING and words[j - 2] in ROAD_NAME_ENDINGS:
        j -= 2
        while j > floor and words[j - 1] in _DETS:
            j -= 1
    elif j - 2 >= floor and words[j - 1] == "of":
        for k in range(j - 2, max(floor, j - 5) - 1, -1):  # "the (big bulge) curve of X"
            if words[k] in _DETS:
                return k if any(w in ROAD_PARTS for w in words[k + 1 : j - 1]) else j
    return j


def side_before_road(words: Sequence[str], start: int, floor: int) -> str | None:
    """The side a phrase in front of a road mention names: "(on) the left side of (the road named) X",
    "on the left along X", "the right lane of X"."""
    j = _road_phrase_start(words, start, floor)
    side = side_before(words, j, floor)
    if side is not None:
        return side
    if j - 1 < floor or words[j - 1] not in _LINKS:
        return None
    return _side_phrase_back(words, j - 1, floor)


def side_after_road(words: Sequence[str], end: int, stop: int) -> str | None:
    """A side phrase straight after a road mention: "along X (Road) on the right (side)", "X, on its
    north side", "X. It is on the left side of the road" is :func:`anaphoric_sides`'."""
    k = end
    while k < stop and words[k] in ROAD_NAME_ENDINGS:
        k += 1
    if k < stop and words[k] == ",":
        k += 1
    if k >= stop or words[k] not in ("on", "to", "at"):
        return None
    k += 1
    while k < stop and words[k] in _DETS:
        k += 1
    if k >= stop or words[k] not in COMPASS_SIDES:
        return None
    side = COMPASS_SIDES[words[k]]
    k += 1
    while k < stop and words[k] in _SIDE_HEADS:
        k += 1
    if k < stop and words[k] == "of":
        return _of_road(words, k + 1, stop, side)
    return side if k >= stop or words[k] in _CLAUSE_END else None


def in_with_phrase(words: Sequence[str], start: int, floor: int) -> bool:
    """The mention is the object of an absolute "with" ("with X Road on the right, it is …"): the
    side that follows is the road's, seen from the target, not the target's."""
    for k in range(start - 1, max(floor, start - 14) - 1, -1):
        if words[k] == "with":
            return True
        if words[k] in _NOT_WITH_OBJECT:
            return False  # "a house with a red roof along X": X is named by "along", not "with"
    return False


def _of_road(words: Sequence[str], k: int, stop: int, side: str) -> str | None:
    """ "… on the right side of the road / of it": the same road; "of the blue car": another thing."""
    while k < stop and words[k] in _DETS:
        k += 1
    return side if k < stop and (words[k] in ROAD_NAME_ENDINGS or words[k] == "it") else None


def anaphoric_sides(words: Sequence[str], floor: int, stop: int) -> list[tuple[int, str]]:
    """Side phrases about "the road" / "the street" with no name: (index of the road noun, side)."""
    out: list[tuple[int, str]] = []
    for i in range(floor + 1, stop):
        if words[i] not in ("road", "street") or words[i - 1] != "the":
            continue
        if i + 1 < stop and words[i + 1] in _NAMING:
            continue  # "the road named X": the name's own mention carries it
        if i - 2 >= floor and words[i - 2] == "of":
            side = _side_phrase_back(words, i - 2, floor) or side_before(words, i - 1, floor)
            if side is not None:
                out.append((i, side))
    return out
