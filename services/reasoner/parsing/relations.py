"""Relation tags of a description and the relation cue in front of a mention.

Tags come from phrase patterns over the normalised words. "Above"/"below"/"left"/"right" are image
words: CityNav annotators looked at a north-up top-down view, so they are read as north/south/west/
east when a compass side is needed (documented guess; the tags themselves stay left_of/right_of).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from services.reasoner.parsing.lexicon import (
    COMPASS_SIDES,
    MOST_SIDES,
    NORTH_UP,
    PREPOSITIONS,
    PUNCT_BOUNDARIES,
    RELATIVES,
    VERBS,
)
from shared.schemas.vocab import Relation

_TAG_PATTERNS: tuple[tuple[Relation, str], ...] = (
    (Relation.BETWEEN, r"\bbetween\b"),
    (
        Relation.NEXT_TO,
        r"\bnext to\b|\bbesides?\b|\badjacent\b|\badjoining\b|\battached to\b|\bconnected to\b|\balongside\b"
        r"|\bside by side\b|\bby (?:the|a|an|its)\b",
    ),
    (Relation.IN_FRONT_OF, r"\bin front\b|\bfront of\b|\bfacing\b|\bfaces\b"),
    (Relation.BEHIND, r"\bbehind\b|\bat the back\b|\bin the back of\b|\bback side\b|\bat the rear\b"),
    (Relation.ACROSS_FROM, r"\bacross\b|\bopposite\b"),
    (Relation.CORNER, r"\bcorner\b|\bintersection\b|\bjunction\b|\bwhere [a-z ]{3,60} meet\b"),
    (Relation.NORTH_OF, r"\bnorth(?:ern|ernmost|east|west)?\b|\babove\b|\bnorth ?- ?(?:east|west)\b"),
    (Relation.SOUTH_OF, r"\bsouth(?:ern|ernmost|east|west)?\b|\bbelow\b|\bsouth ?- ?(?:east|west)\b"),
    (Relation.EAST_OF, r"\beast(?:ern|ernmost)?\b|\b(?:north|south) ?-? ?east\b"),
    (Relation.WEST_OF, r"\bwest(?:ern|ernmost)?\b|\b(?:north|south) ?-? ?west\b"),
    (Relation.LEFT_OF, r"\bleft\b"),
    (Relation.RIGHT_OF, r"\bright (?:of|side|hand)\b|\bto (?:the|its|your) right\b|\bon (?:the|its|your) right\b"),
    (
        Relation.INSIDE,
        r"\binside\b|\bwithin\b|\bin (?:the|a|an|its|this|his) (?:\w+ ){0,2}(?:parking|lot|driveway|drive|yard|garden"
        r"|grounds|car park)\b",
    ),
    (
        Relation.ON_ROAD,
        r"\bon (?:the|a) (?:road|street)\b|\bon the street\b|\bin the middle of the (?:road|street)\b"
        r"|\bparked on (?:the )?\w+ (?:road|avenue|street|drive|grove|lane)\b",
    ),
    (Relation.NEAR, r"\bnear(?:by)?\b|\bclose to\b|\bclosed to\b|\baround\b|\bunder (?:a|the)\b"),
    (
        Relation.ORDINAL,
        r"\b(?:first|second|third|fourth|fifth|sixth|seventh|eighth|ninth|tenth|last|1st|2nd|3rd|\d+th|middle"
        r"|farthest|furthest|nearest|closest|top ?-?most|bottom ?-?most|upmost)\b"
        r"|\b\d+ (?:houses|buildings|cars|homes)\b",
    ),
    (Relation.ROW, r"\brows?\b|\bcolumns?\b|\bline of\b|\bin line\b|\bin a line\b|\bmiddle lane\b"),
    (
        Relation.EDGE_OF_MAP,
        r"\b(?:edge|corner|end|side|border) of the (?:map|scene|image|picture|area)\b|\bcut off\b"
        r"|\bpartially (?:visible|shown)\b|\bof the map\b",
    ),
)
_COMPILED = tuple((rel, re.compile(p)) for rel, p in _TAG_PATTERNS)


def relation_tags(words: Sequence[str]) -> list[Relation]:
    """Relation tags in order of first appearance."""
    return list(relation_phrases(words))


def relation_phrases(words: Sequence[str]) -> dict[Relation, str]:
    """Each relation tag (in order of first appearance) → the words of its first mention."""
    text = " ".join(words)
    hits: list[tuple[int, Relation, str]] = []
    for rel, pattern in _COMPILED:
        m = pattern.search(text)
        if m:
            hits.append((m.start(), rel, m.group(0)))
    return {rel: phrase for _, rel, phrase in sorted(hits, key=lambda h: h[0])}


#: Phrases just before a mention and the relation they give it (longest first).
_CUES: tuple[tuple[tuple[str, ...], Relation], ...] = tuple(
    sorted(
        (
            (("in", "between"), Relation.BETWEEN),
            (("between",), Relation.BETWEEN),
            (("next", "to"), Relation.NEXT_TO),
            (("beside",), Relation.NEXT_TO),
            (("besides",), Relation.NEXT_TO),
            (("adjacent", "to"), Relation.NEXT_TO),
            (("attached", "to"), Relation.NEXT_TO),
            (("connected", "to"), Relation.NEXT_TO),
            (("adjoining",), Relation.NEXT_TO),
            (("by",), Relation.NEXT_TO),
            (("against",), Relation.NEXT_TO),
            (("in", "front", "of"), Relation.IN_FRONT_OF),
            (("front", "of"), Relation.IN_FRONT_OF),
            (("facing",), Relation.IN_FRONT_OF),
            (("behind",), Relation.BEHIND),
            (("back", "of"), Relation.BEHIND),
            (("across", "from"), Relation.ACROSS_FROM),
            (("across", "the", "street", "from"), Relation.ACROSS_FROM),
            (("across", "the", "road", "from"), Relation.ACROSS_FROM),
            (("across",), Relation.ACROSS_FROM),
            (("opposite", "of"), Relation.ACROSS_FROM),
            (("opposite",), Relation.ACROSS_FROM),
            (("corner", "of"), Relation.CORNER),
            (("intersection", "of"), Relation.CORNER),
            (("near",), Relation.NEAR),
            (("close", "to"), Relation.NEAR),
            (("closed", "to"), Relation.NEAR),
            (("around",), Relation.NEAR),
            (("under",), Relation.NEAR),
            (("north", "of"), Relation.NORTH_OF),
            (("south", "of"), Relation.SOUTH_OF),
            (("east", "of"), Relation.EAST_OF),
            (("west", "of"), Relation.WEST_OF),
            (("above",), Relation.NORTH_OF),
            (("below",), Relation.SOUTH_OF),
            (("left", "of"), Relation.LEFT_OF),
            (("right", "of"), Relation.RIGHT_OF),
            (("inside",), Relation.INSIDE),
            (("within",), Relation.INSIDE),
            (("in",), Relation.INSIDE),
            (("on",), Relation.ON_ROAD),
            (("along",), Relation.ON_ROAD),
            (("off",), Relation.ON_ROAD),
            (("of",), Relation.INSIDE),  # "the parking lot of X": the target is in X's grounds
        ),
        key=lambda c: -len(c[0]),
    )
)
_DETS = frozenset({"the", "a", "an", "its", "this", "that", "his", "her", "their"})
_SIDE_FILLERS = frozenset({"the", "a", "an", "its", "of", "side", "part", "end", "tip", "to", "hand", "-", "edge"})

_SIDES: dict[str, str] = {
    **COMPASS_SIDES,
    **{w: NORTH_UP.get(s, s) for w, s in MOST_SIDES.items()},
    **{d: d for d in ("northeast", "northwest", "southeast", "southwest")},
    "above": "north",
    "below": "south",
}


#: Nouns of a partitive: in "a row of tall trees", "a pair of houses", "a line of parked cars" the
#: head is the plural after "of", and "of" is no cue of its own (not "the parking lot of X").
PARTITIVES = frozenset(
    {"row", "rows", "line", "lines", "column", "pair", "couple", "group", "set", "cluster", "string", "bunch"}
    | {"handful", "number", "series", "terrace", "block", "collection", "queue", "cluster", "few"}
)
#: Partitives that are a line of things: a vehicle "in" one stands in the same row as the others.
ROW_PARTITIVES = frozenset({"row", "rows", "line", "lines", "column", "queue", "string"})
_PARTITIVE_FILLERS = frozenset({"parked", "standing", "stopped", "sitting", "lined", "other"})
#: What ends the partitive's noun phrase on its left (its cue, a conjunction, a clause).
_PHRASE_STOPS = PREPOSITIONS | VERBS | RELATIVES | PUNCT_BOUNDARIES | {"and", "or", ",", "it", "them", "there"}


def partitive_before(words: Sequence[str], index: int, floor: int) -> tuple[int, str] | None:
    """The start of the "a (long) row of (parked)" in front of ``index`` and its noun, or None."""
    j = index
    while j > floor and (words[j - 1] in _DETS or words[j - 1] in _PARTITIVE_FILLERS):
        j -= 1
    if j - 2 < floor or words[j - 1] != "of" or words[j - 2] not in PARTITIVES:
        return None
    noun = words[j - 2]
    k = j - 2
    while k > floor and index - k < 8 and words[k - 1] not in _PHRASE_STOPS:
        k -= 1  # "a long row of", "the front row of": its determiner and adjectives
    return k, noun


def cue_before(words: Sequence[str], index: int, floor: int) -> Relation | None:
    """The relation phrase ending just before ``index`` (determiners skipped), not before ``floor``.

    Past a partitive ("beside a row of tall trees") the cue is the one before the partitive phrase;
    a vehicle in a row or line of others is in their row."""
    partitive = partitive_before(words, index, floor)
    if partitive is not None:
        k, noun = partitive
        rel = _cue_at(words, k, floor)
        if noun in ROW_PARTITIVES and rel is Relation.INSIDE:
            return Relation.ROW
        return rel
    return _cue_at(words, index, floor)


def _cue_at(words: Sequence[str], index: int, floor: int) -> Relation | None:
    j = index
    while j > floor and words[j - 1] in _DETS:
        j -= 1
    for phrase, rel in _CUES:
        n = len(phrase)
        if j - n >= floor and tuple(words[j - n : j]) == phrase:
            return rel
    return None


def side_before(words: Sequence[str], index: int, floor: int) -> str | None:
    """Compass side named just before a mention: "north of X", "on the south side of X", "left of X"."""
    j = index
    skipped: set[str] = set()
    while j > floor and words[j - 1] in _SIDE_FILLERS:
        skipped.add(words[j - 1])
        j -= 1
    if j <= floor or words[j - 1] not in _SIDES:
        return None
    w = words[j - 1]
    if w in NORTH_UP and "of" not in skipped:
        return None
    return _SIDES[w]


#: Words between a neighbour and the relation that follows it ("a red car parked diagonally next to it").
_PARTICIPLES = frozenset(
    {
        "parked",
        "sitting",
        "standing",
        "stopped",
        "is",
        "are",
        "diagonally",
        "vertically",
        "horizontally",
        "right",
        "just",
    }
)
_BACK = frozenset({"it", "them", "this", "the", "its"})


def cue_after(words: Sequence[str], end: int, stop: int) -> Relation | None:
    """A neighbour's relation said after it, pointing back at the target: "a red car parked next to
    it", "a black car on its left", "a white car to the left", "a van behind it" (the target is next
    to / near that neighbour)."""
    k = end
    while k < stop and k - end < 4 and words[k] in _PARTICIPLES:
        k += 1
    tail = words[k : k + 5]
    for phrase, rel in _CUES:
        n = len(phrase)
        if tuple(tail[:n]) == phrase and rel in _BACK_RELATIONS and n < len(tail) and tail[n] in _BACK:
            return Relation.NEXT_TO if rel is Relation.NEXT_TO else Relation.NEAR
    if len(tail) >= 3 and tail[0] in ("on", "at", "to") and tail[1] in ("its", "the") and tail[2] in ("left", "right"):
        return Relation.NEXT_TO  # "a black car on its left (side)"
    return None


_BACK_RELATIONS = frozenset({Relation.NEXT_TO, Relation.BEHIND, Relation.IN_FRONT_OF, Relation.NEAR})
