"""Object mentions in an instruction and the noun phrase around each one.

There is no POS tagger: a mention is a lexicon noun (or a two-word compound) that is not part of a
landmark reference ("the National Probation Service building", "the road named Regina Drive") and
not a modifier of another noun ("garage doors", "shed building"). Its phrase reaches left over
non-boundary words (determiners, adjectives, colours) and right over ``with ... roof`` style
modifiers, which is what colour and part assignment need.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from services.reasoner.parsing.attribute_words import COLORS
from services.reasoner.parsing.colors import ColorGroup, groups
from services.reasoner.parsing.landmarks import Mention
from services.reasoner.parsing.lexicon import (
    COMPOUNDS,
    NOUNS,
    NUMBER_WORDS,
    PARTS,
    PREPOSITIONS,
    PUNCT_BOUNDARIES,
    RELATIVES,
    VERBS,
    is_plural_noun,
    lemma,
    misspelt_noun,
)
from shared.schemas.vocab import ObjectClass

#: Nouns that, right after a landmark name, only say what kind of landmark it is.
LANDMARK_KIND_NOUNS = frozenset(
    {"building", "road", "street", "avenue", "lane", "footpath", "stadium", "store", "shop", "office", "hall"}
)
LEFT_BOUNDARY = PREPOSITIONS | VERBS | RELATIVES | PUNCT_BOUNDARIES
RIGHT_STOP = (PREPOSITIONS - {"with"}) | VERBS | RELATIVES | PUNCT_BOUNDARIES | {"it", "there"}


@dataclass(frozen=True, slots=True)
class ObjMention:
    cls: ObjectClass
    start: int  # first token of the noun (a compound's first word)
    head: int  # last token of the noun
    lemma: str
    plural: bool

    @property
    def end(self) -> int:
        return self.head + 1


def find_objects(words: Sequence[str], landmarks: Sequence[Mention]) -> list[ObjMention]:
    """Object mentions left to right, landmark references excluded."""
    in_landmark: set[int] = set()
    attached: set[int] = set()
    for m in landmarks:
        in_landmark.update(range(m.start, m.end))
        if m.end < len(words) and lemma(words[m.end]) in LANDMARK_KIND_NOUNS:
            attached.add(m.end)
        # "the road named Regina Drive", "the building called One Stop"
        if m.start >= 2 and words[m.start - 1] in ("named", "called") and lemma(words[m.start - 2]) in NOUNS:
            attached.add(m.start - 2)
    out: list[ObjMention] = []
    i = 0
    n = len(words)
    while i < n:
        w = words[i]
        if not w or i in in_landmark or i in attached:
            i += 1
            continue
        nxt = words[i + 1] if i + 1 < n else ""
        if (w, nxt) in COMPOUNDS and i + 1 not in in_landmark:
            out.append(ObjMention(COMPOUNDS[(w, nxt)], i, i + 1, f"{w} {nxt}", False))
            i += 2
            continue
        base = lemma(w)
        if base not in NOUNS:
            base = misspelt_noun(w) or base
        if base in NOUNS and not _is_modifier(words, i):
            out.append(ObjMention(NOUNS[base], i, i, base, is_plural_noun(w)))
        i += 1
    return out


def _is_modifier(words: Sequence[str], i: int) -> bool:
    """A noun in front of another noun or a part is a modifier ("garage doors", "shed building")."""
    if i + 1 >= len(words):
        return False
    nxt = words[i + 1]
    if nxt in PARTS and nxt not in ("front", "side", "top", "line", "lines"):
        return True
    return lemma(nxt) in NOUNS and NOUNS[lemma(nxt)] is not ObjectClass.OTHER and lemma(words[i]) != "parking"


def premodifier_start(words: Sequence[str], m: ObjMention, floor: int, heads: set[int]) -> int:
    """First token of the words in front of a mention that still describe it."""
    j = m.start
    while j > floor and m.start - j < 10:
        w = words[j - 1]
        if w in LEFT_BOUNDARY or (j - 1) in heads:
            break
        j -= 1
        if w in _PHRASE_OPENERS and not _elliptic_conjunct(words, j, floor):
            break  # an article opens the noun phrase: what is left of it ("… Lane, a red car") is another
    return j


def modified_mention(
    words: Sequence[str], objs: Sequence[ObjMention], start: int, end: int, floor: int, heads: set[int]
) -> ObjMention | None:
    """The mention whose pre-modifiers hold ``words[start:end]`` ("a red car in front of a
    white-roofed house": the roof is the house's, not the car's), or None."""
    after = [o for o in objs if o.start >= end]
    if not after:
        return None
    o = min(after, key=lambda m: m.start)
    return o if premodifier_start(words, o, floor, heads - {o.head}) <= start else None


_PHRASE_OPENERS = frozenset({"a", "an", "the", "this", "that", "these", "those", "another"})


def _elliptic_conjunct(words: Sequence[str], j: int, floor: int) -> bool:
    """ "a dark blue and a white truck": the first conjunct's noun is the second's, so its colour
    words belong to this phrase too.

    It stays an exception to the walker's rule that an article opens a phrase, not a case of it:
    without part-of-speech tags the walker cannot tell an elided noun ("a dark blue [truck] and a
    white truck") from a finished phrase ("… Lane, a red car and a white van"); a colour word right
    before "and" is the one sign the texts give that the noun was left out. Widening it to any
    adjective would take "a large and a small house" too, but also "a tall and …" clauses that
    are no ellipsis, with nothing in the labels to check it on."""
    return j - 2 >= floor and words[j - 1] == "and" and words[j - 2] in COLORS


def right_extent(words: Sequence[str], m: ObjMention, ceiling: int, heads: set[int]) -> int:
    """End (exclusive) of the ``with ... roof`` modifiers after a mention."""
    j = m.end
    while j < ceiling and j - m.end < 16:
        w = words[j]
        if w in RIGHT_STOP or j in heads:
            break
        j += 1
    return j


def phrase_colors(words: Sequence[str], m: ObjMention, floor: int, ceiling: int, heads: set[int]) -> list[ColorGroup]:
    """Colour groups of a mention's phrase (in front of it, and its ``with`` modifiers)."""
    start = premodifier_start(words, m, floor, heads)
    found = groups(words, start, m.start)
    end = right_extent(words, m, ceiling, heads)
    for g in groups(words, m.end, end):
        part = g.part or part_within(words, g.end, end, 4)
        found.append(ColorGroup(g.colors, g.start, g.end, part or "unattached"))
    return found


def part_within(words: Sequence[str], start: int, end: int, reach: int) -> str | None:
    for k in range(start, min(end, start + reach)):
        if words[k] in PARTS:
            return PARTS[words[k]]
    return None


def count_of(words: Sequence[str], m: ObjMention, floor: int) -> int:
    """How many objects the mention names (1 unless "two buildings", "multiple houses", a plural)."""
    for k in range(max(floor, m.start - 4), m.start):
        w = words[k]
        if w in NUMBER_WORDS and w != "one":
            return NUMBER_WORDS[w]
        if w.isdigit() and 1 < int(w) < 50:
            return int(w)
    return 2 if m.plural else 1
