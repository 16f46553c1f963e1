"""Typos in the words a parse hinges on: "cornre" → "corner", "driveawy" → "driveway", "parekd" → "parked".

Nouns have their own repair (:func:`~services.reasoner.parsing.lexicon.misspelt_noun`); this is the
same idea for the structural words — a misspelt "corner" loses the count's origin, a misspelt
"driveway" puts a car on the road. A word is repaired only when it is not a word the parser knows,
has four letters or more, keeps its first letter and is one edit (a swap counts as one; a four-letter
word only a dropped letter: "frnt", "souh") or one doubled letter away from exactly one cue word.
A word of a landmark name is never touched (it runs before grounding, so "the corenr of" cannot be
grounded to a "Kestrel Couriers").
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
from dataclasses import replace
from functools import lru_cache

from rapidfuzz.distance import OSA

from services.reasoner.parsing.attribute_words import COLORS
from services.reasoner.parsing.lexicon import NOUNS, ORDINALS, PARTS, PREPOSITIONS, VERBS, lemma
from services.reasoner.parsing.text import Token

CUE_WORDS: tuple[str, ...] = (
    "corner",
    "junction",
    "intersection",
    "driveway",
    "between",
    "across",
    "behind",
    "beside",
    "front",
    "opposite",
    "parked",
    "parking",
    "northernmost",
    "southernmost",
    "westernmost",
    "easternmost",
    "middle",
    "centre",
    "north",
    "south",
    "right",
    "bottom",
    "street",
    "along",
    "driving",
    "travelling",
    "side",
    "next",
    "near",
    "close",
    "meets",
    *ORDINALS,
)
_KNOWN = frozenset(NOUNS) | frozenset(PARTS) | frozenset(COLORS) | PREPOSITIONS | VERBS | frozenset(CUE_WORDS)


def _undoubled(word: str) -> Iterable[str]:
    for i in range(1, len(word)):
        if word[i] == word[i - 1]:
            yield word[:i] + word[i + 1 :]


@lru_cache(maxsize=16384)
def repair(word: str) -> str:
    """The cue word a typo stands for, or the word itself."""
    if len(word) < 4 or not word.isalpha() or word in _KNOWN or lemma(word) in NOUNS:
        return word
    hits = {c for c in _undoubled(word) if c in CUE_WORDS}
    for cue in CUE_WORDS:
        if cue[0] != word[0] or len(cue) < 5 or abs(len(cue) - len(word)) > 1:
            continue
        if len(word) == 4 and len(cue) != 5:
            continue
        if OSA.distance(word, cue) <= 1:
            hits.add(cue)
    return next(iter(hits)) if len(hits) == 1 else word


def repair_tokens(tokens: Sequence[Token], protected: Collection[str]) -> list[Token]:
    """``tokens`` with typos of cue words repaired; words in ``protected`` (landmark names) are kept."""
    out = []
    for t in tokens:
        fixed = t.text if t.text in protected else repair(t.text)
        out.append(t if fixed == t.text else replace(t, text=fixed))
    return out
