"""Colour words that are no colour: the head of a compound noun, or a word of a name.

A colour word is a colour only when it modifies the head noun of its phrase. The parser has no
part-of-speech tagger, so this module reads the structure the words themselves show and takes the
colour sense away (the word is marked with :data:`NOT_A_COLOUR`) where the word is not a modifier:

* **it is the head** — the noun phrase ends right after it (a preposition, verb, relative or stop
  follows) and a noun modifier or a bare determiner stands before it: "the bowling green next to",
  "by the village green.", "facing the green." A colour predicate or an elided noun has a copula,
  an adverb, a shade or another colour word before it ("it is dark green", "a red and a white
  car"); an adjective before a colour is followed by its noun ("an old red bungalow"), which the
  lexicon may not know, so only a boundary after the colour ends the phrase;
* **it is part of a name** — capitalised as written before a capitalised word that is no object,
  part or colour, or is a road noun ("the White Horse pub", "Red Lion", "on Green Lane"); a
  capital alone is no name ("The Black car", "a smaller Green Building"). A text in title case or
  capitals throughout says nothing by its case and is left alone.

One-word compounds ("greenhouse", "Redhill") never were colour words. Words of a grounded landmark
mention are left as they are (the readers mask them anyway, and grounding reads them).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

from services.reasoner.parsing.attribute_words import (
    COLOR_FILLERS,
    COLOR_JOINERS,
    COLORS,
    DARKER,
    ISH,
    LIGHTER,
    SHAPE_WORDS,
    SIZE_WORDS,
)
from services.reasoner.parsing.lexicon import (
    DETERMINERS,
    NOUNS,
    NUMBER_WORDS,
    PARTS,
    PREPOSITIONS,
    PUNCT_BOUNDARIES,
    RELATIVES,
    ROAD_NOUNS,
    VERBS,
    lemma,
)
from services.reasoner.parsing.text import Token

#: Appended to a colour word that is not a colour: no colour table knows the marked form.
NOT_A_COLOUR = "~"

#: Words that may stand right before a colour used as an adjective or predicate (so the colour
#: after them is no compound head): copulas and looks, shades and finishes, degree adverbs.
_BEFORE_ADJECTIVE = frozenset(
    {
        "is", "are", "was", "were", "be", "been", "looks", "look", "appears", "seems", "painted", "coloured",
        "colored", "all", "mostly", "entirely", "completely", "quite", "rather", "fairly", "pretty", "not",
        "metallic", "matte", "matt", "shiny", "glossy", "pastel", "dull", "faded", "vivid", "neon", "muted",
        "off", "one", "other", "another", "same", "both", "either", "neither", "its", "their",
    }
)  # fmt: skip
_FUNCTION = (
    DETERMINERS
    | PREPOSITIONS
    | VERBS
    | RELATIVES
    | PUNCT_BOUNDARIES
    | COLOR_FILLERS
    | COLOR_JOINERS
    | LIGHTER
    | DARKER
    | _BEFORE_ADJECTIVE
)


def _colour(word: str) -> bool:
    return word in COLORS or word in ISH


def _noun_modifier(word: str) -> bool:
    """Could ``word`` be a noun in front of a compound's head ("bowling", "village", "cricket")?"""
    return (
        word.isalpha()
        and len(word) >= 3
        and word not in _FUNCTION
        and not _colour(word)
        and word not in SIZE_WORDS
        and word not in SHAPE_WORDS
        and word not in NUMBER_WORDS
        and word not in PARTS  # "with roof white": the part's colour, said after it
        and lemma(word) not in NOUNS  # "a car, white in colour": the object's
        and not word.endswith(("ly", "ed"))
    )


def _phrase_ends(words: Sequence[str], j: int) -> bool:
    """The noun phrase ends before ``j``: the text ends, or a preposition, verb, relative or stop
    or a comma follows ("the bowling green next to ..."). Not a word the lexicon does not know, which may be
    the head ("an old red bungalow"), nor "and" ("an old red and white car")."""
    if j >= len(words):
        return True
    nxt = words[j]
    return nxt in PREPOSITIONS or nxt in VERBS or nxt in RELATIVES or nxt in PUNCT_BOUNDARIES or nxt == ","


def is_compound_head(words: Sequence[str], i: int) -> bool:
    """Is the colour word at ``i`` the head noun of its phrase ("the bowling green")?"""
    if i == 0 or not _phrase_ends(words, i + 1):
        return False
    prev = words[i - 1]
    if _noun_modifier(prev):
        return True
    # "facing the green.": a determiner, then the phrase ends (not "a red and a white car")
    return prev in ("the", "a") and not (i >= 2 and words[i - 2] in COLOR_JOINERS)


def _title(raw: str) -> bool:
    return len(raw) > 1 and raw[0].isupper() and raw[1:].islower()


def _case_speaks(raws: Sequence[str]) -> bool:
    """Does the writer's case mean anything? Not in a text that is in title case or capitals throughout."""
    alpha = [r for r in raws if r.isalpha() and len(r) > 3]
    if not alpha:
        return False
    lower = sum(1 for r in alpha if r.islower())
    return lower * 2 >= len(alpha)


def in_a_name(raws: Sequence[str], i: int) -> bool:
    """Is the capitalised colour word at ``i`` (as written) a word of a name: is the next word a
    capitalised word that names no object, part or colour ("the White Horse pub", "Red Lion"), or
    a road noun ("Green Lane")? Describers capitalise colours at will ("The Black car", "a
    smaller Green Building", "a brownish Red Roof"), so a capital alone makes no name."""
    if not _title(raws[i]) or i + 1 >= len(raws) or not _title(raws[i + 1]):
        return False
    nxt = raws[i + 1].lower()
    if nxt in ROAD_NOUNS:
        return True
    return not (_colour(nxt) or nxt in PARTS or lemma(nxt) in NOUNS or nxt in COLOR_FILLERS)


def mark_colour_nouns(tokens: Sequence[Token], text: str, protected: Collection[int] = ()) -> list[str]:
    """The tokens' words, each colour word that is no colour (see the module docstring) marked."""
    words = [t.text for t in tokens]
    raws = [text[t.start : t.end] if len(text[t.start : t.end]) == len(t.text) else t.text for t in tokens]
    case = _case_speaks(raws)
    out = list(words)
    for i, w in enumerate(words):
        if not _colour(w) or i in protected:
            continue
        if is_compound_head(words, i) or (case and in_a_name(raws, i)):
            out[i] = w + NOT_A_COLOUR
    return out
