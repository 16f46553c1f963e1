"""Counts along a road from a place on it that no landmark names: its end, its corner.

"the last house on X", "the second to last building along X", "the 3rd house from the (far) end of
X", "the first building at the corner of X": the count starts at a place *on* X — its dead end, or
where another road meets it — so there is no landmark to count from. Such a count becomes
``Ordinal(n, "end" | "corner", along=X)``, which memory counts along X's centre line from that place
(:class:`shared.schemas.query.SelectOrdinal`). "Last" is the first from the end: a traveller entering
X meets its last house at the far end.

A count whose noun is not the target is of a reference object: "the car in front of the second
building from the end of X" counts buildings, and the target vehicle stands at the one counted
(:attr:`RoadCount.counted`); any other mismatch is returned as a reason, not as a count of the target.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from services.reasoner.opchain import Ordinal
from services.reasoner.parsing.lexicon import NUMBER_WORDS, ORDINALS, ROAD_NAME_ENDINGS
from services.reasoner.parsing.objects import ObjMention
from shared.schemas.vocab import VEHICLE_CLASSES, ObjectClass

#: Words for a place on a road a count starts from, by the memory side they stand for.
ROAD_PLACES: dict[str, str] = {"end": "end", "corner": "corner", "junction": "corner", "intersection": "corner"}
_LAST = frozenset({"last", "final"})
_ON = frozenset({"on", "along", "of", "down", "in", "at", "up"})
_SKIP = frozenset({"the", "a", "an", "this", "that", "-"})
_PLACE_FILLERS = frozenset({"the", "far", "very", "dead", "other", "opposite", "-"})
_HYPHEN = frozenset({"-"})
#: Places a count may run along that are not roads ("from the end of the row", "of the map").
_NOT_ROADS = frozenset({"row", "rows", "line", "lot", "map", "park", "parking", "image", "picture", "block"})
_STOPS = frozenset({".", ",", ";", "!", "?", "from", "which", "that", "who"})
#: How far after the count its noun and the road may be ("the last semi-detached house on X").
REACH = 8

LandmarkAt = Callable[[int], str | None]


@dataclass(frozen=True, slots=True)
class RoadCount:
    """A count along a road from a place on it, or why one found is not a count of the target."""

    ordinal: Ordinal | None
    reason: str | None = None
    counted: ObjectClass | None = None  # the class counted, when the target stands at one of them


def road_place_count(
    words: Sequence[str],
    landmark_at: LandmarkAt,
    is_road: Callable[[str], bool],
    anchor_road: str | None,
    objs: Sequence[ObjMention] = (),
    target: ObjectClass | None = None,
    default: bool = False,
) -> RoadCount | None:
    """The first count in the text that runs along a road from its end or corner (see the module).

    ``anchor_road``: the road the target is on, for "from the end of the road" that names none;
    ``objs`` and ``target``: the object mentions and the target's class, to tell a count of the
    target from a count of a reference object. ``default``: read instead a count on a road that
    names no origin at all ("the third house on the left side of X"), counted from X's corners —
    where one enters X; tried last, after every count that names where it starts.
    """
    roads = _Roads(words, landmark_at, is_road, anchor_road)
    for i in range(len(words)):
        found = _on_road(words, i, roads) if default else _from_last(words, i, roads) or _from_place(words, i, roads)
        if found is None:
            continue
        ordinal, counted_to = found
        noun = next((o for o in objs if i < o.head < counted_to), None)
        if noun is None or target in (None, ObjectClass.OTHER) or noun.cls is target:
            return RoadCount(ordinal)
        if noun.cls is ObjectClass.BUILDING and target in VEHICLE_CLASSES:
            return RoadCount(ordinal, counted=noun.cls)  # the vehicle at (in front of) the counted house
        why = f"count from the {ordinal.from_side} of {ordinal.along} is of a {noun.lemma}, not the target"
        return RoadCount(None, why)
    return None


@dataclass(frozen=True, slots=True)
class _Roads:
    words: Sequence[str]
    landmark_at: LandmarkAt
    is_road: Callable[[str], bool]
    anchor: str | None

    def after(self, j: int, anchor_ok: bool) -> tuple[str, int] | None:
        """The road named within REACH words after ``j`` behind a preposition ("on X", "of the road"
        = the anchor road when ``anchor_ok``), and where it is; None past a clause end."""
        w = self.words
        for k in range(j, min(len(w), j + REACH)):
            if w[k] in _STOPS:
                return None
            if w[k] not in _ON:
                continue
            m = _skip(w, k + 1, _SKIP)
            if m < len(w) and w[m] in _NOT_ROADS:
                return None
            name = self.landmark_at(m) if m < len(w) else None
            if name is not None and self.is_road(name):
                return name, m
            if anchor_ok and self.anchor is not None and m < len(w) and w[m] in ROAD_NAME_ENDINGS:
                return self.anchor, m
        return None


def _from_last(words: Sequence[str], i: int, roads: _Roads) -> tuple[Ordinal, int] | None:
    """ "the last / final / penultimate / second to last / last but one <noun> on X" → counted from
    X's end (the last is the first from it), with the index of the road."""
    w = words[i]
    pos: int | None = None
    j = i + 1
    if w in _LAST and i > 0 and words[i - 1] in ("the", "its"):
        pos = 1
        if j + 1 < len(words) and words[j] == "but" and words[j + 1] in NUMBER_WORDS:
            pos, j = 1 + NUMBER_WORDS[words[j + 1]], j + 2
    elif w == "penultimate":
        pos = 2
    elif w in ORDINALS:
        k = _skip(words, j, _HYPHEN)
        last = _skip(words, k + 1, _HYPHEN)
        if k < len(words) and words[k] in ("to", "from") and last < len(words) and words[last] == "last":
            pos, j = ORDINALS[w], last + 1
    if pos is None:
        return None
    road = roads.after(j, anchor_ok=True)
    return None if road is None else (Ordinal(pos, "end", along=road[0]), road[1])


def _from_place(words: Sequence[str], i: int, roads: _Roads) -> tuple[Ordinal, int] | None:
    """ "the 3rd house from the (far) end of X", "the first building at the corner of X": counted
    from that place on X ("from the end" alone: on the road the target is on)."""
    pos = ORDINALS.get(words[i])
    if pos is None or not 1 <= pos <= 50:
        return None
    k = i + 1
    while k < len(words) and k - i <= REACH and words[k] not in ("from", "at", "by", "on", "in", ".", ",", ";"):
        k += 1
    if k >= len(words) or words[k] not in ("from", "at", "by", "on", "in"):
        return None
    m = _skip(words, k + 1, _PLACE_FILLERS)
    if m >= len(words) or words[m] not in ROAD_PLACES:
        return None
    road = roads.after(m + 1, anchor_ok=True)
    if road is None and words[k] == "from" and roads.anchor is not None and not _of_something(words, m + 1):
        road = (roads.anchor, m)  # "the second house from the end": of the road it is on
    return None if road is None else (Ordinal(pos, ROAD_PLACES[words[m]], along=road[0]), road[1])


def _on_road(words: Sequence[str], i: int, roads: _Roads) -> tuple[Ordinal, int] | None:
    """ "the third house on (the left side of) X": no origin named, so counted from X's corners."""
    pos = ORDINALS.get(words[i])
    if pos is None or not 1 <= pos <= 50 or i == 0 or words[i - 1] not in ("the", "its"):
        return None
    road = roads.after(i + 1, anchor_ok=False)
    return None if road is None else (Ordinal(pos, "corner", along=road[0]), road[1])


def _of_something(words: Sequence[str], k: int) -> bool:
    """ "(the end) of the row / of the map": a place on something other than a road."""
    return k < len(words) and words[k] in ("of", "with")


def _skip(words: Sequence[str], k: int, skip: frozenset[str]) -> int:
    while k < len(words) and words[k] in skip:
        k += 1
    return k
