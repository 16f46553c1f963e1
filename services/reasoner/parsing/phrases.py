"""Relation phrases by meaning: many wordings of one relation → the one wording the parser reads.

A relation phrase is built from a *head* that carries the meaning and a few structural slots
around it; the table below is written per head, not per sentence the describers use:

* a **contrastive side** — "(on|at|to) the other/far/opposite side of (the street) (from|to)" — is
  *across from*; so is "over/across the way/road/street from";
* a **rear** head — "at the back of", "to the rear of", "in the back garden of", "round the back of",
  "behind the back yards of" — is *behind*;
* an **outside / out front** head — "just outside", "right out front of" — is *in front of*;
* a **flanking** head — "flanked by", "sandwiched between", "bookended by", "with … on either
  side" — is *between*, and so is the frame "with X on one side and Y on the other";
* a symmetric relation **pointing back** from the object of "with" — "with X right next to it",
  "with X alongside it" — is that relation to X ("next to X"); "with X in front of it" is left as
  written (X is in front of the target: a house with a car, not a car in front of X);
* a **contact** head — "alongside", "abutting", "neighbouring", "joined to", "to the side of" — is
  *next to*; a **proximity** head — "not far from", "in the vicinity of", "a short walk from" — is
  *near*;
* **British and American nouns**: "the drive" is a driveway, "a forecourt" a parking lot,
  "whose roof is black" / "has a roof that is black" / "having a roof painted black" put the colour
  in front of the part ("with a black roof", "has a black roof").

:func:`canonical_tokens` rewrites the tokens of such a phrase into the canonical wording
("across from", "behind", "in front of", "between", "next to", "near", "driveway") that the
cue tables of :mod:`.relations` and :mod:`.roles` read, so each downstream step sees one form.
Words of a landmark mention are never rewritten. Each rewrite is recorded as a :class:`Rewrite`
(the parse reports which phrase it read as which relation).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

from services.reasoner.parsing.attribute_words import COLORS, ISH
from services.reasoner.parsing.lexicon import DETERMINERS, PARTS, ROAD_NOUNS
from services.reasoner.parsing.text import Token

#: Words that put the target on the far side of a carriageway ("the other side of the street").
CONTRAST = frozenset({"other", "far", "opposite", "facing", "across"})
REAR = frozenset({"back", "rear", "backside"})
REAR_AREAS = frozenset({"garden", "gardens", "yard", "yards", "side", "end", "part"})
FLANK = frozenset({"flanked", "bookended", "bracketed", "sandwiched", "wedged", "squeezed", "nestled"})
CONTACT = frozenset(
    {"alongside", "abutting", "neighbouring", "neighboring", "bordering", "flush", "touching", "joined", "joining"}
)
_SLOT_DETS = DETERMINERS | {"your", "another"}

Slot = tuple[frozenset[str], bool]  # (alternatives, optional)


def _p(spec: str) -> tuple[Slot, ...]:
    """ "(a|b) c? d" → slots; a word set may be named by ``@NAME`` (see :data:`_SETS`)."""
    out: list[Slot] = []
    for raw in spec.split():
        optional = raw.endswith("?")
        item = raw.rstrip("?")
        words = _SETS[item[1:]] if item.startswith("@") else frozenset(item.strip("()").split("|"))
        out.append((words, optional))
    return tuple(out)


_SETS: dict[str, frozenset[str]] = {
    "DET": _SLOT_DETS,
    "ROAD": ROAD_NOUNS,
    "CONTRAST": CONTRAST,
    "REAR": REAR,
    "REAR_AREA": REAR_AREAS,
    "FLANK": FLANK,
    "CONTACT": CONTACT,
    "INTENS": frozenset({"just", "right", "directly", "immediately", "straight", "slightly"}),
}

#: (pattern, canonical words). Longest match wins; a ``from``/``to``/``of`` left off the pattern
#: stays in the text, so "on the other side of the street from X" → "across from X".
CONSTRUCTIONS: tuple[tuple[tuple[Slot, ...], tuple[str, ...]], ...] = (
    # across: a contrastive side of a carriageway, or over the road
    (_p("(on|at|to|from)? @DET? @CONTRAST (side|sides|end) of @DET? @ROAD (from|to)"), ("across", "from")),
    (_p("(on|at|to)? @DET? @CONTRAST (side|sides) of @DET? @ROAD"), ("across", "the", "street")),
    (_p("(on|at|to)? @DET? @CONTRAST (side|sides) (from|to)"), ("across", "from")),
    (_p("(on|at|to)? @DET? @CONTRAST (side|sides) of"), ("across", "from")),
    (_p("(over|across) @DET? @ROAD (from|to)"), ("across", "from")),
    (_p("(opposite|facing) (to)"), ("opposite",)),
    # behind: a rear head
    (_p("behind @DET? @REAR? (garden|gardens|yard|yards|backyard|backyards) of"), ("behind",)),
    (_p("(at|to|in|on|round|around)? @DET @REAR @REAR_AREA? (parking|car)? (area|lot|park)? of"), ("behind",)),
    (_p("(in|at) @DET (backyard|backyards|backgarden) of"), ("behind",)),
    # in front: outside / out front
    (_p("@INTENS? outside (of)?"), ("in", "front", "of")),
    (_p("@INTENS? out front of"), ("in", "front", "of")),
    (_p("@INTENS? out (the)? front"), ("in", "front", "of")),
    (_p("@INTENS? (in|at) @DET front of"), ("in", "front", "of")),
    # between: flanking heads
    (_p("@FLANK (in)? (between|by|on|at)? (both|either)? (sides|side)? (by)?"), ("between",)),
    (_p("(in|at) @DET middle of"), ("between",)),
    # next to: contact heads
    (_p("@INTENS? @CONTACT (on)? (to|with|onto)?"), ("next", "to")),
    (_p("@INTENS? (to|at|on|by) @DET side of"), ("next", "to")),
    (_p("side by side with"), ("next", "to")),
    # near: proximity heads
    (_p("(not|nt) (far|too) (far)? (from|away)"), ("near",)),
    (_p("(a|an) (short|little) (walk|way|distance) (from|away)"), ("near",)),
    (_p("in @DET (vicinity|neighbourhood|neighborhood|area) of"), ("near",)),
    (_p("close by"), ("near",)),
    # nouns: the drive, the forecourt, a lorry park
    (_p("@DET (drive|drives|drive-way|driveways|drive)"), ("the", "driveway")),
    (_p("drive way"), ("driveway",)),
    (_p("@DET (forecourt|forecourts)"), ("the", "parking", "lot")),
)
#: Words that end a phrase's object: a head left without one ("parked outside.") is the one described.
_CLAUSE_END = frozenset({".", ",", ";", "!", "?", "and", "but", "with", "next", "beside", "near", "while"})
#: "the middle of" reads as between only before an object pair; elsewhere (the road) it is left alone.
_MIDDLE = ("between",)


@dataclass(frozen=True, slots=True)
class Rewrite:
    """One phrase read by meaning: its words in the text and the canonical words it became."""

    start: int  # token index in the text as written
    end: int
    text: str
    canonical: str


def _match(words: Sequence[str], i: int, slots: Sequence[Slot], protected: Collection[int]) -> int:
    """End index of a match of ``slots`` at ``i`` (−1 if none); protected tokens never match."""
    j = i
    for alts, optional in slots:
        if j < len(words) and j not in protected and words[j] in alts:
            j += 1
        elif not optional:
            return -1
    return j if j > i else -1


def _colour_run(words: Sequence[str], i: int) -> int:
    j = i
    n = len(words)
    while j < n and (
        words[j] in COLORS
        or words[j] in ISH
        or words[j] in ("and", "light", "dark", "-")
        or (j + 2 < n and words[j + 1] == "-" and words[j + 2] in COLORS)  # "slate-grey"
    ):
        j += 1
    while j > i and words[j - 1] in ("and", "-"):
        j -= 1
    return j


#: Heads that give the target a part: "with a roof …", "(that) has a roof …", "having a roof …".
_POSSESSION = frozenset({"with", "has", "have", "having", "featuring", "sporting", "boasting"})
_COPULA = frozenset({"is", "are", "was", "looks", "appears", "seems"})
_PARTICIPLES = frozenset({"painted", "coloured", "colored", "finished", "done", "covered", "tiled", "in"})


def _part_clause(words: Sequence[str], i: int) -> tuple[int, tuple[str, ...]] | None:
    """A colour said of a part in a relative or copular clause → the colour as the part's
    pre-modifier (end index, canonical words): "whose roof is black", "with a roof that is black",
    "has a roof which is black", "having a roof painted black" → "with/has/having a black roof"."""
    w = words
    n = len(w)
    if w[i] == "whose" and i + 2 < n and w[i + 1] in PARTS:
        head, part, k = "with", w[i + 1], i + 2
    elif w[i] in _POSSESSION and i + 3 < n and w[i + 1] in ("a", "an", "its", "the") and w[i + 2] in PARTS:
        head, part, k = w[i], w[i + 2], i + 3
        if w[k] in ("that", "which"):
            k += 1
        elif w[k] not in _PARTICIPLES:
            return None  # "with a roof" and nothing said of it
    else:
        return None
    if k < n and w[k] in _COPULA:
        k += 1
    elif k >= n or w[k] not in _PARTICIPLES:
        return None
    while k < n and w[k] in ("all", "mostly", "entirely", "a", *_PARTICIPLES):
        k += 1
    end = _colour_run(w, k)
    if end == k:
        return None
    return end, (head, "a", *w[k:end], part)


#: Symmetric relation heads that may follow the object of "with" and point back at the one
#: described: "with a grey car right next to it" is "next to a grey car". The converse ones stay as
#: written: "a house with a car in front of it" is a house with a car (the car is in front, not it).
_BACK_HEADS: dict[tuple[str, ...], tuple[str, ...]] = {
    ("next", "to"): ("next", "to"),
    ("adjacent", "to"): ("next", "to"),
    ("beside",): ("next", "to"),
    ("alongside",): ("next", "to"),
    ("against",): ("next", "to"),
    ("opposite",): ("across", "from"),
    ("across", "from"): ("across", "from"),
    ("near",): ("near",),
    ("close", "to"): ("near",),
}
_BACK_OBJECTS = frozenset({"it", "them", "this"})
_FRAME_STOP = frozenset({".", ",", ";", "!", "?", "with", "that", "which", "who", "it"})
MAX_FRAME_OBJECT = 8  # words of the object of "with" in a frame


def _object_end(words: Sequence[str], i: int, tails: Sequence[tuple[str, ...]]) -> tuple[int, int] | None:
    """The end of a short object starting at ``i`` that one of ``tails`` follows (object end, tail end)."""
    for k in range(i + 1, min(len(words), i + MAX_FRAME_OBJECT + 1)):
        if words[k - 1] in _FRAME_STOP:
            return None
        for tail in tails:
            if tuple(words[k : k + len(tail)]) == tail:
                return k, k + len(tail)
    return None


def _with_frame(words: Sequence[str], i: int) -> tuple[int, list[str | int]] | None:
    """A relation whose object is the object of "with" ("with X right next to it" → "next to X";
    "with X on one side and Y on the other" → "between X and Y"; "has X on both sides (of it)" →
    "between X and X"): the end of the frame and its new words (an int is the index of a word of the
    text kept as it is)."""
    if words[i] not in _FRAME_HEADS:
        return None
    both = _both_sides(words, i)
    if both is not None:
        return both
    if words[i] != "with":
        return None
    tails = [
        (*intens, *head, obj)
        for head in _BACK_HEADS
        for obj in _BACK_OBJECTS
        for intens in ((), *((w,) for w in _SETS["INTENS"]))
    ]
    one_side = [("on", "one", "side", "and"), ("on", "one", "side", ",", "and"), ("to", "one", "side", "and")]
    back = _object_end(words, i + 1, tails)
    if back is not None:
        k, end = back
        head = next(h for h in _BACK_HEADS if tuple(words[end - 1 - len(h) : end - 1]) == h)
        return end, [*_BACK_HEADS[head], *range(i + 1, k)]
    first = _object_end(words, i + 1, one_side)
    if first is None:
        return None
    k, j = first
    other = [("on", "the", "other", "side"), ("on", "the", "other"), ("to", "the", "other"), ("on", "its", "other")]
    second = _object_end(words, j, other)
    if second is None:
        return None
    k2, end = second
    if end < len(words) and words[end] in ("side", "one"):
        end += 1
    return end, ["between", *range(i + 1, k), "and", *range(j, k2)]


#: What may open a frame whose object is flanked: "with X on both sides", "it has X on either side".
_FRAME_HEADS = frozenset({"with", "has", "have", "having"})
_EACH = frozenset({"both", "either", "each"})


def _both_sides(words: Sequence[str], i: int) -> tuple[int, list[str | int]] | None:
    """ "(with|has) X on both / either / each side(s) (of it)" → "between X and X"."""
    tails = [(prep, each, side) for prep in ("on", "at", "to") for each in _EACH for side in ("side", "sides")]
    found = _object_end(words, i + 1, tails)
    if found is None:
        return None
    k, end = found
    if tuple(words[end : end + 2]) in (("of", "it"), ("of", "them"), ("of", "this")):
        end += 2
    return end, ["between", *range(i + 1, k), "and", *range(i + 1, k)]


def canonical_tokens(tokens: Sequence[Token], protected: Collection[int] = ()) -> tuple[list[Token], list[Rewrite]]:
    """The tokens with every relation phrase in its canonical wording, and the rewrites made."""
    words = [t.text for t in tokens]
    out: list[Token] = []
    rewrites: list[Rewrite] = []
    i = 0
    while i < len(words):
        best_end: int = -1
        best: tuple[str, ...] = ()
        frame = _with_frame(words, i) if i not in protected else None
        if frame is not None:
            end, new = frame
            a, b = tokens[i].start, tokens[end - 1].end
            out.extend(tokens[w] if isinstance(w, int) else Token(w, a, b) for w in new)
            said = " ".join(words[w] if isinstance(w, int) else w for w in new)
            rewrites.append(Rewrite(i, end, " ".join(words[i:end]), said))
            i = end
            continue
        if i not in protected:
            clause = _part_clause(words, i)
            if clause is not None and not any(k in protected for k in range(i, clause[0])):
                best_end, best = clause
            for slots, canonical in CONSTRUCTIONS:
                end = _match(words, i, slots, protected)
                if end > best_end and not (canonical == _MIDDLE and not _before_pair(words, end)):
                    best_end, best = end, canonical
        if best_end < 0 or list(best) == words[i:best_end]:
            out.append(tokens[i])
            i += 1
            continue
        a, b = tokens[i].start, tokens[best_end - 1].end
        if best[-1:] == ("of",) and (best_end >= len(words) or words[best_end] in _CLAUSE_END):
            best = (*best, "it")  # "a car parked outside." / "sits out front": in front of the one described
        out.extend(Token(word, a, b) for word in best)
        rewrites.append(Rewrite(i, best_end, " ".join(words[i:best_end]), " ".join(best)))
        i = best_end
    return out, rewrites


def _before_pair(words: Sequence[str], end: int) -> bool:
    """ "in the middle of two cars" / "of a red and a white car": a pair follows (not "of the road")."""
    window = words[end : end + 8]
    if any(w in ("row", "rows", "line") for w in window[:3]):
        return False  # "in the middle of the row of cars": a place in the row (a count), not between two
    return "and" in window or (bool(window) and window[0] in ("two", "both", "the", "a") and "cars" in window)
