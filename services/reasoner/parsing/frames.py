"""Counts that need a frame of reference: egocentric sides, extremes, counts from an end or a house.

* **Egocentric frames.** "the second house on the left if you come from X", "the fourth building on
  the left from X heading down Y", "the first house on the right on Y when you turn from X": a
  traveller enters the road Y at its junction with X and counts the houses on one hand. That is a
  count from X along Y, kept on the traveller's ``left``/``right`` (:class:`Ordinal.travel_side`),
  which the memory service resolves against Y's direction away from X.
* **Extremes.** "the bottom-most house", "the farthest building to the right", "the second bottom
  house", "the upmost building": the first (or n-th) from that side of the candidates.
* **From the other end.** "the second to last house", "the last but one", "the penultimate car":
  the n-th counted from the opposite side.
* **From a house.** "3 houses to the right of the house at the intersection with X", "2 doors down
  from the house facing X": the house at X is the first from X, so the target is the (n+1)-th.

What none of these can say — a count "from the edge of the map", "from the end of the road" when no
road is named or on (:mod:`.road_counts` reads those that are), "towards X" (the count's origin is the
far end) — is returned as a reason, so the parse can report it. "(keep) X behind you" is a traveller
coming from X, like "coming from X".
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from services.reasoner.opchain import Ordinal
from services.reasoner.parsing.lexicon import COMPASS, NUMBER_WORDS, OPPOSITE, ORDINALS, SIDES
from services.reasoner.parsing.ordinals import ROW_WORDS

MOTION = frozenset(
    {
        "come",
        "comes",
        "coming",
        "turn",
        "turns",
        "turning",
        "turned",
        "drive",
        "driving",
        "head",
        "heading",
        "go",
        "going",
        "enter",
        "entering",
        "walk",
        "walking",
        "travel",
        "travelling",
        "traveling",
        "take",
        "taking",
        "approach",
        "approaching",
        "move",
        "moving",
        "fly",
        "flying",
        "proceed",
        "proceeding",
        "continue",
        "continuing",
        "starting",
        "start",
        "arrive",
        "arriving",
        "pull",
        "pulling",
    }
)
INTO = frozenset({"onto", "into", "down", "along", "up", "on", "to"})
HANDS = frozenset({"left", "right"})
_EXTREME_SIDES: dict[str, str] = {**SIDES, "up": "top"}
_ORIGIN_LINKS = frozenset({"faces", "facing", "fronting", "fronts", "overlooking", "with"})
_FROM_HOUSE = frozenset({"houses", "buildings", "homes", "doors", "properties", "plots", "cars"})
_UNCOUNTABLE_ORIGINS = frozenset({"edge", "end", "beginning", "start", "border", "map"})

LandmarkAt = Callable[[int], str | None]


@dataclass(frozen=True, slots=True)
class Frame:
    """A count read with its frame, or why a count found could not be given one."""

    ordinal: Ordinal | None
    reason: str | None = None


def _position_at(words: Sequence[str], i: int) -> int | str | None:
    w = words[i]
    if w == "last":
        return "last"
    return ORDINALS.get(w)


def _hand_after(words: Sequence[str], i: int, stop: int, reach: int = 12) -> str | None:
    """ "on the left", "on your right", "to your left", "left-hand side" after index ``i``."""
    for k in range(i, min(stop, i + reach)):
        if words[k] in HANDS and k > 0 and words[k - 1] in ("the", "your", "its", "one", "s"):
            return words[k]
        if words[k] in HANDS and k + 1 < len(words) and words[k + 1] in ("hand", "-"):
            return words[k]
    return None


def _origin(words: Sequence[str], a: int, b: int, landmark_at: LandmarkAt) -> tuple[str | None, str | None, bool]:
    """(the road a traveller comes from, the road they go along, heading *towards* the first)."""
    origin: str | None = None
    along: str | None = None
    towards = False
    for k in range(a, b):
        w = words[k]
        if w in ("from", "towards", "toward") and k + 1 < b:
            name = landmark_at(_skip_det(words, k + 1, b))
            if name is None:
                continue
            window = words[max(a, k - 5) : k]
            moving = any(x in MOTION for x in window) or any(x in ("if", "when", "as", "once") for x in window)
            after = words[k + 2 : k + 8]
            moving = moving or any(x in MOTION for x in after)
            if moving and origin is None:
                origin, towards = name, w != "from"
        elif w in ("after", "past") and k + 1 < b and (name := landmark_at(_skip_det(words, k + 1, b))) is not None:
            if origin is None or towards:
                origin, towards = name, False  # "the second house on the right after X": counted on from X
        elif origin is None and (name := landmark_at(k)) is not None and _behind_you(words, k, b):
            origin, towards = name, False  # "(keep / with) X behind you": the traveller has come from X
        elif w in INTO and k + 1 < b:
            name = landmark_at(_skip_det(words, k + 1, b))
            if name is not None and along is None and name != origin:
                along = name
    return origin, along, towards


def _behind_you(words: Sequence[str], k: int, b: int) -> bool:
    """ "X behind you", "X at your back" after the mention starting at ``k``."""
    e = k + 1
    while e < b and words[e] == "_":  # the rest of the (masked) name
        e += 1
    return words[e : e + 2] == ["behind", "you"] or words[e : e + 3] == ["at", "your", "back"]


def _skip_det(words: Sequence[str], k: int, b: int) -> int:
    while k < b and words[k] in ("the", "a", "an"):
        k += 1
    return k


def travel_frame(words: Sequence[str], sents: Sequence[tuple[int, int]], landmark_at: LandmarkAt) -> Frame | None:
    """An egocentric count: position, the hand it is on, where the traveller comes from."""
    for a, b in _paragraph(sents):
        for i in range(a, b):
            pos = _position_at(words, i)
            if pos is None:
                continue
            hand = _hand_after(words, i, b) or _hand_before(words, a, i)
            origin, along, towards = _origin(words, a, b, landmark_at)
            if origin is None:
                if hand is not None:
                    return Frame(None, f"'{words[i]} … on the {hand}': no road the count starts from")
                continue
            if towards:
                return Frame(None, f"count heading towards {origin}: it starts at the road's far end")
            return Frame(Ordinal(pos, from_landmark=origin, travel_side=hand, along=along))
    return None


def _hand_before(words: Sequence[str], a: int, i: int) -> str | None:
    for k in range(max(a, i - 6), i):
        if words[k] in HANDS and k > 0 and words[k - 1] in ("the", "your"):
            return words[k]
    return None


def _paragraph(sents: Sequence[tuple[int, int]]) -> list[tuple[int, int]]:
    """A frame may span two sentences ("… if you come from X. It is on your left."): both at once."""
    if len(sents) <= 1:
        return list(sents)
    return [(sents[0][0], sents[min(1, len(sents) - 1)][1]), *sents[1:]]


def extreme(words: Sequence[str]) -> Ordinal | None:
    """ "bottom-most", "top most", "farthest to the right", "second bottom", "second to last"."""
    n = len(words)
    for i, w in enumerate(words):
        nxt = words[i + 1] if i + 1 < n else ""
        nxt2 = words[i + 2] if i + 2 < n else ""
        glued = w.removesuffix("most")
        if nxt in ROW_WORDS:
            continue  # "the easternmost row": which row (a row count), not which object of it
        if w.endswith("most") and glued in _EXTREME_SIDES and glued:
            return Ordinal(_count_before(words, i), _EXTREME_SIDES[glued])
        if w in _EXTREME_SIDES and (nxt == "most" or (nxt == "-" and nxt2 == "most")):
            return Ordinal(_count_before(words, i), _EXTREME_SIDES[w])
        if w in ("farthest", "furthest", "extreme", "very"):
            side = _side_after_superlative(words, i + 1, n, 0 if w in ("extreme", "very") else 3)
            if side is not None:
                return Ordinal(_count_before(words, i), side)
        if w in ORDINALS and nxt == "-" and nxt2 in ("top", "bottom"):
            nxt, nxt2 = nxt2, words[i + 3] if i + 3 < n else ""  # "second-bottom"
        if w in ORDINALS and nxt in ("top", "bottom") and ORDINALS[w] > 1 and nxt2 not in ("of", "row"):
            return Ordinal(ORDINALS[w], _EXTREME_SIDES[nxt])
        if w == "at" and nxt == "the" and nxt2 in ("top", "bottom") and _of_a_lot_or_row(words, i + 3):
            return Ordinal(1, _EXTREME_SIDES[nxt2])  # "parked at the top of the car park"
        if w in ORDINALS and nxt in ("to", "from") and nxt2 == "last":
            return Ordinal(ORDINALS[w], "right")  # counted from the other end than "from the left"
        if w == "last" and nxt == "but" and nxt2 in ("one", "two"):
            return Ordinal(1 + NUMBER_WORDS[nxt2], "right")
        if w == "penultimate":
            return Ordinal(2, "right")
    return None


def _of_a_lot_or_row(words: Sequence[str], k: int) -> bool:
    """ "of the parking lot / car park / row / line" from ``k``."""
    tail = [w for w in words[k : k + 4] if w not in ("the", "a", "its", "this")]
    return len(tail) >= 2 and tail[0] == "of" and tail[1] in ("parking", "lot", "car", "carpark", "row", "line")


def _side_after_superlative(words: Sequence[str], i: int, n: int, head_words: int) -> str | None:
    """ "(farthest) to the right", "(farthest) building on the left": the side, over up to
    ``head_words`` words of the head noun phrase."""
    for j in range(i, min(n, i + head_words + 1)):
        if words[j] in ("to", "on"):
            k = _skip_det(words, j + 1, n)
            return _EXTREME_SIDES.get(words[k]) if k < n else None
        if words[j] in (".", ",", ";", "from", "of"):
            return None
    return None


def _count_before(words: Sequence[str], i: int) -> int:
    """ "the second bottom-most": 2; "the bottom-most": 1."""
    if i > 0 and words[i - 1] in ORDINALS:
        return ORDINALS[words[i - 1]]
    return 1


def from_house(words: Sequence[str], landmark_at: LandmarkAt) -> Ordinal | None:
    """ "3 houses to the right of the house at the intersection with X" → the 4th from X."""
    n = len(words)
    for i, w in enumerate(words[:-1]):
        count = int(w) if w.isdigit() and 0 < int(w) < 40 else NUMBER_WORDS.get(w)
        if count is None or words[i + 1] not in _FROM_HOUSE:
            continue
        window = words[i + 2 : i + 16]
        if not any(x in ("of", "from", "past", "after") for x in window[:6]):
            continue
        named = [(k, name) for k in range(i + 2, min(n, i + 24)) if (name := landmark_at(k)) is not None]
        if named:
            return Ordinal(count + 1, from_landmark=_count_origin(words, named))
    return None


def _count_origin(words: Sequence[str], named: Sequence[tuple[int, str]]) -> str:
    """The landmark a count "N houses from the house …" starts at: the one that house faces or is at
    the corner with ("the house on X that faces Y": Y; "at the intersection of X and Y": the second
    road, the first being the road counted along), else the first named."""
    for k, name in named:
        if k > 0 and words[k - 1] in _ORIGIN_LINKS:
            return name
    if len(named) >= 2 and any(
        w in ("intersection", "corner", "junction") for w in words[named[0][0] - 4 : named[0][0]]
    ):
        return named[1][1]
    return named[0][1]


def uncountable(words: Sequence[str]) -> str | None:
    """A count from something the chain cannot name: "second from the edge of the map"."""
    for i, w in enumerate(words):
        if w != "from" or i == 0:
            continue
        k = _skip_det(words, i + 1, len(words))
        if k < len(words) and words[k] in _UNCOUNTABLE_ORIGINS:
            before = words[max(0, i - 6) : i]
            if any(x in ORDINALS or x == "last" for x in before):
                return f"count from the {words[k]}: no landmark names where it starts"
    return None


def flip(side: str) -> str:
    return OPPOSITE.get(side, side)


_HEADING_VERBS = frozenset({"heading", "going", "driving", "travelling", "traveling", "moving", "facing", "walking"})


def heading(words: Sequence[str], a: int, b: int) -> str | None:
    """The compass heading of a traveller: "heading west", "from its east end" (→ west)."""
    for k in range(a, b - 1):
        w, nxt = words[k], words[k + 1]
        if w in _HEADING_VERBS and nxt in COMPASS:
            return nxt
        end = k + 3 < b and words[k + 3] in ("end", "side")
        if w == "from" and end and words[k + 1] in ("its", "the") and words[k + 2] in COMPASS:
            return COMPASS[(COMPASS.index(words[k + 2]) + 2) % 4]
    return None


def hand_to_compass(hand: str, head: str) -> str:
    """The compass side on a traveller's hand: heading west, the left hand is south."""
    turn = -1 if hand == "left" else 1
    return COMPASS[(COMPASS.index(head) + turn) % 4]


def hand_sides(
    words: Sequence[str], sents: Sequence[tuple[int, int]], landmark_at: LandmarkAt
) -> list[tuple[str, str]]:
    """(road, compass side) for each sentence that puts the target on a hand with a heading:
    "on your left as you come along X from its east end" → (X, south)."""
    out: list[tuple[str, str]] = []
    for a, b in _paragraph(sents):
        hand = _hand_after(words, a, b, reach=b - a)
        head = heading(words, a, b)
        if hand is None or head is None:
            continue
        _, along, _ = _origin(words, a, b, landmark_at)
        if along is not None:
            out.append((along, hand_to_compass(hand, head)))
    return out
