"""Counts in a description: which object of a line ("4th from the right", "the 6th house from the corner
with X", "the 5th house from Marsh Grove") and which row of a parking lot ("the northernmost row",
"the 2nd row from the top", "the middle row").

A count of objects and a count of rows are kept apart ("the third car from the right in the southernmost
row" is both), and a count *from a landmark* names the landmark (the corner road it starts at), which
:mod:`services.reasoner.opchain` turns into a count by distance from it along the road the target fronts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from services.reasoner.opchain import Ordinal
from services.reasoner.parsing.lexicon import MOST_SIDES, NOUNS, ORDINALS, SIDES, lemma
from shared.schemas.vocab import ObjectClass

#: "the northernmost row", "the top row": the first row from that side.
ROW_ENDS: dict[str, str] = {**SIDES, **MOST_SIDES}
MIDDLE = frozenset({"middle", "centre", "center", "central"})
ROW_WORDS = frozenset({"row", "rows", "line", "lane", "column", "columns", "aisle"})
#: Line nouns that are a row only in a car park (elsewhere "the right lane" is a lane of a road).
LOT_ROW_WORDS = frozenset({"lane", "column", "aisle"})
_LOT_NOUNS = frozenset({"parking", "lot", "carpark", "park"})
_FILLERS = frozenset({"the", "far", "very", "extreme"})
_CORNER_WORDS = frozenset({"corner", "junction", "intersection", "end"})
LOOKAHEAD = 5


@dataclass(frozen=True, slots=True)
class Counts:
    objects: Ordinal | None  # which object of a line
    row: Ordinal | None  # which row of a lot
    #: the class ``objects`` counts when it is not the target's: "the car in front of the second
    #: house from the end of X" counts houses, and the target stands at the one counted
    counted: ObjectClass | None = None


def _position(word: str) -> int | str | None:
    if word == "last":
        return "last"
    pos = ORDINALS.get(word)
    return pos if pos is not None and 1 <= pos <= 50 else None


def find_counts(
    words: Sequence[str],
    landmark_at: Callable[[int], str | None],
    corner_origin: str | None,
) -> Counts:
    """The object count and the row count of a text.

    ``landmark_at(i)``: the landmark whose mention starts at token ``i`` (None if none);
    ``corner_origin``: the landmark a count "from the corner" starts at (the corner's other road).
    """
    objects: Ordinal | None = None
    row: Ordinal | None = None
    n = len(words)
    for i, w in enumerate(words):
        pos = _position(w)
        if pos is None:
            continue
        j = i + 1
        while j < n and j - i <= LOOKAHEAD and words[j] not in ("from", ".", ",", ";"):
            j += 1
        is_row = _counts_rows(words[i + 1 : j])
        if j >= n or words[j] != "from":
            if is_row and row is None:
                row = Ordinal(pos, "top", "row")  # "the 2nd row" with no side: counted from the top
            elif not is_row and objects is None and _in_a_line(words[i + 1 : j]):
                objects = Ordinal(pos, "top" if _VERTICAL & set(words[i + 1 : j]) else "left")
            continue
        k = j + 1
        while k < n and words[k] in _FILLERS:
            k += 1
        nxt = words[k] if k < n else ""
        if not is_row and _map_edge_at(words, k):
            objects = objects or Ordinal(pos, "map_edge")
        elif nxt in SIDES:
            if is_row:
                row = row or Ordinal(pos, SIDES[nxt], "row")
            else:
                objects = objects or Ordinal(pos, SIDES[nxt])
        elif not is_row and nxt in _CORNER_WORDS and corner_origin is not None:
            objects = objects or Ordinal(pos, from_landmark=corner_origin)
        elif not is_row and (name := landmark_at(k)) is not None:
            objects = objects or Ordinal(pos, from_landmark=name, along=_end_of(words, k, landmark_at))
    if row is None:
        row = _row_phrase(words)
    if objects is None and _in_the_middle_of_a_row(words):
        objects = Ordinal("middle")  # the middle one of the row, counted along it (memory: its long axis)
    return Counts(objects, row)


def _counts_rows(after: Sequence[str]) -> bool:
    """Does the ordinal count rows? Its head is the first noun after it: "the 2nd row (of cars)"
    counts rows, "the second car in a line of parked cars" counts cars along the line."""
    for w in after:
        if w in ROW_WORDS:
            return True
        if lemma(w) in NOUNS and NOUNS[lemma(w)] not in (ObjectClass.OTHER, ObjectClass.PARKING_LOT):
            return False  # (a lot's word modifies the row: "the 2nd parking row")
    return False


_VERTICAL = frozenset({"vertical", "column", "columns"})


def _in_a_line(after: Sequence[str]) -> bool:
    """ "the fourth house in the vertical line", "the first car on the row of six": the ordinal
    counts objects along a row it names (from its left end; a vertical one from its top)."""
    return any(
        w in ("in", "on", "of") and any(x in ROW_WORDS for x in after[k + 1 : k + 4]) for k, w in enumerate(after)
    )


def _in_the_middle_of_a_row(words: Sequence[str]) -> bool:
    """ "in / at the middle of the row (of parked cars)": the middle one of that row."""
    return any(
        words[i] in ("in", "at")
        and words[i + 1 : i + 5] in (["the", "middle", "of", "the"], ["the", "centre", "of", "the"])
        and words[i + 5] in ("row", "line")
        for i in range(len(words) - 5)
    )


def _end_of(words: Sequence[str], k: int, landmark_at: Callable[[int], str | None]) -> str | None:
    """ "(from) the X end of Y" / "the X corner of Y": the count runs along Y from its end at X."""
    e = k + 1
    while e < len(words) and words[e] == "_":  # the rest of X's (masked) name
        e += 1
    if e + 1 >= len(words) or words[e] not in ("end", "corner", "side") or words[e + 1] != "of":
        return None
    f = e + 2
    while f < len(words) and words[f] in ("the", "a"):
        f += 1
    return landmark_at(f) if f < len(words) else None


_EDGE_WORDS = frozenset({"edge", "corner", "border", "side", "end", "boundary"})
_MAP_WORDS = frozenset({"map", "scene", "image", "picture", "view", "frame"})


def _map_edge_at(words: Sequence[str], k: int) -> bool:
    """ "(from) the edge / corner / border of the map": the count runs in from the map's edge."""
    tail = [w for w in words[k : k + 4] if w not in ("the", "this")]
    return len(tail) >= 3 and tail[0] in _EDGE_WORDS and tail[1] == "of" and tail[2] in _MAP_WORDS


def _row_phrase(words: Sequence[str]) -> Ordinal | None:
    """ "the middle row", "the northernmost row", "the top row" (no ordinal number); in a car park
    also "the right lane" / "the left column"."""
    nouns = {"row", "line"} | (LOT_ROW_WORDS if _LOT_NOUNS & set(words) else set())
    for i, w in enumerate(words[:-1]):
        if words[i + 1] not in nouns:
            continue
        if w in MIDDLE:
            return Ordinal("middle", "top", "row")
        if w in ROW_ENDS:
            return Ordinal(1, ROW_ENDS[w], "row")
    return None
