"""The target of a description and what is said of it: its noun phrase, colours, parts and attributes.

The *target* is the head of the leading noun phrase ("The large white building across ..."), after an
introduction ("This is a ...", "it is the ...") or a leading context phrase ("On Regina Drive in the
parking lot of the McDonald's this gray car ..."); a colour phrase with no noun before "that parked"
is a car; an unknown head noun may be classed by MiniLM. Its colours are its pre-modifiers, ``with
... walls``, predicates ("It is white"), and for a plural target the members it enumerates ("two
houses, one white house ..."); roof colours are the ``roof`` attribute.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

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
from services.reasoner.parsing.colors import ColorGroup, groups
from services.reasoner.parsing.lexicon import (
    CONTEXT_STARTERS,
    DETERMINERS,
    INTRO_PATTERNS,
    NOUNS,
    NUMBER_WORDS,
    ORDINALS,
    PARTS,
    lemma,
)
from services.reasoner.parsing.objects import (
    LEFT_BOUNDARY,
    ObjMention,
    count_of,
    modified_mention,
    phrase_colors,
    premodifier_start,
)
from services.reasoner.semantic import SemanticClassifier
from shared.schemas.vocab import VEHICLE_CLASSES, Color, ObjectClass


def sentence_of(sents: Sequence[tuple[int, int]], i: int) -> tuple[int, int]:
    """The (start, end) of the sentence holding token ``i``."""
    for a, b in sents:
        if a <= i < b:
            return a, b
    return (0, len(sents) and sents[-1][1])


class TargetReader:
    """Finds the target mention and reads what the text says of it."""

    def __init__(
        self,
        words: list[str],
        objs: list[ObjMention],
        sents: list[tuple[int, int]],
        semantic: SemanticClassifier | None,
    ) -> None:
        self.words = words
        self.objs = objs
        self.sents = sents
        self.semantic = semantic
        self.heads = {o.head for o in objs}
        self.members: set[int] = set()
        self._target_cache: ObjMention | None = None

    # --- the target -------------------------------------------------------------------------

    def find_target(self) -> ObjMention | None:
        for a, b in self.sents:
            t = self._target_in(a, b)
            if t is not None:
                return t
        return None

    def _target_in(self, a: int, b: int) -> ObjMention | None:
        w = self.words
        in_s = [o for o in self.objs if a <= o.start < b]
        k = _after_intro(w, a, b)
        if k is not None:
            o = self._np_at(in_s, k, b)
            if o is not None:
                return o
        start = k if k is not None else a
        if start < b and w[start] in CONTEXT_STARTERS:
            o = self._after_anaphor(in_s, start, b)
            if o is not None:
                return o
        o = self._np_at(in_s, start, b)
        if o is not None:
            return o
        o = self._headless(start, b)
        if o is not None:
            return o
        return in_s[0] if in_s else None

    def _np_at(self, in_s: Sequence[ObjMention], k: int, b: int) -> ObjMention | None:
        """The first mention at or after ``k`` if only noun-phrase words lie in between."""
        for o in in_s:
            if o.start < k:
                continue
            between = self.words[k : o.start]
            if len(between) <= 10 and not any(x in LEFT_BOUNDARY for x in between):
                return o
            return None
        return None

    def _after_anaphor(self, in_s: Sequence[ObjMention], a: int, b: int) -> ObjMention | None:
        """ "With X in the corner, it is the black car" / "On Regina Drive ... this gray car"."""
        w = self.words
        for j in range(a, b):
            nxt = w[j + 1] if j + 1 < b else ""
            if w[j] in ("it", "these", "this", "they") and nxt in ("is", "are"):
                o = self._np_at(in_s, j + 2, b)
                if o is not None:
                    return o
            elif w[j] == "this":
                o = self._np_at(in_s, j + 1, b)
                if o is not None:
                    return o
        for j in range(a, b):
            if w[j] == ",":
                o = self._np_at(in_s, j + 1, b)
                if o is not None:
                    return o
        return None

    def _headless(self, a: int, b: int) -> ObjMention | None:
        """A leading phrase without a known noun: "The black and silver that parked ..." (a car),
        or an unknown head noun that MiniLM can class ("The bungalow with ...")."""
        w = self.words
        j = a
        while j < b and w[j] not in LEFT_BOUNDARY and j - a < 10:
            j += 1
        span = w[a:j]
        if not span:
            return None
        has_colour = bool(groups(span))
        after = w[j + 1] if j + 1 < b else ""
        if has_colour and j < b and w[j] in ("that", "which") and after in ("parked", "is", "was", "sits"):
            return ObjMention(ObjectClass.CAR, j, j, "car", False)
        last = span[-1]
        if self.semantic is not None and _unknown_word(last):
            cls = self.semantic.classify(last)
            if cls is not None:
                return ObjMention(cls, j - 1, j - 1, last, last.endswith("s"))
        return None

    # --- colours of the target ----------------------------------------------------------------

    def target_groups(self, t: ObjMention) -> list[ColorGroup]:
        a, b = sentence_of(self.sents, t.start)
        found = phrase_colors(self.words, t, a, b, self.heads - {t.head})
        if found and all(g.part == "unattached" for g in found):
            found = []
        found += self._predicates(t)
        found += self._owned_parts(t, found)
        if count_of(self.words, t, a) > 1 or t.plural:
            found += self._members(t)
        return found

    def _owned_parts(self, t: ObjMention, already: list[ColorGroup]) -> list[ColorGroup]:
        """Part colours said of the target away from its phrase: "It has a red roof.", "the house
        on Selly Street that has a brown roof", "..., the 4th house from Tudor Lane, with a grey roof"."""
        w = self.words
        seen = {(g.start, g.end) for g in already}
        out: list[ColorGroup] = []
        for a, b in self.sents:
            for g in groups(w, a, b):
                # A wall said of the target away from its phrase is often a garden wall: not its colour.
                if g.part in (None, "unattached", "wall") or (g.start, g.end) in seen:
                    continue
                owner = self._owner(a, g)
                if owner is not None and owner.head == t.head:
                    out.append(g)
        return out

    def _owner(self, a: int, g: ColorGroup) -> ObjMention | None:
        """Whose part a colour group describes: the object of the sentence's "it has ...", the
        mention whose pre-modifiers it is ("in front of a white-roofed house": the house's), or the
        nearest object mentioned before it (landmarks are not objects)."""
        w = self.words
        i = g.start
        if w[a : a + 2] in (["it", "has"], ["it", "is"], ["its", "roof"]) or w[a : a + 3] == ["it", "also", "has"]:
            return self._target_cache
        modified = modified_mention(w, self.objs, g.start, g.end, a, self.heads)
        if modified is not None:
            return modified
        before = [o for o in self.objs if a <= o.head < i]
        if not before:
            return None
        owner = before[-1]
        between = w[owner.head + 1 : i]
        if any(x in (".", ";") for x in between):
            return None
        return owner

    def _predicates(self, t: ObjMention) -> list[ColorGroup]:
        """ "It is white", "The other building is brown", "One of the buildings is reddish"."""
        w = self.words
        out: list[ColorGroup] = []
        family = _family(t.cls)
        for a, b in self.sents:
            for j in range(a, b):
                if w[j] not in ("is", "are"):
                    continue
                if not self._subject_is_target(a, j, t, family):
                    continue
                k = j + 1
                while k < b and w[k] in ("a", "an", "mostly", "all", "mainly", "painted", "entirely"):
                    k += 1
                for g in groups(w, k, min(b, k + 8)):
                    if g.start != k:
                        break
                    nxt = w[g.end] if g.end < b else ""
                    if g.part is None and (not nxt or lemma(nxt) not in NOUNS or NOUNS[lemma(nxt)] in family):
                        out.append(g)
                    break
        return out

    def _subject_is_target(self, a: int, j: int, t: ObjMention, family: frozenset[ObjectClass]) -> bool:
        w = self.words
        start = a
        for k in range(j - 1, a - 1, -1):
            if w[k] in (",", "and"):
                start = k + 1
                break
        subj = w[start:j]
        if subj == ["it"]:
            return True
        if not subj or len(subj) > 4:
            return False
        base = lemma(subj[-1])
        if base not in NOUNS or NOUNS[base] not in family:
            return False
        rest = subj[:-1]
        return all(x in DETERMINERS or x in ("other", "one", "of", "target") for x in rest)

    def _members(self, t: ObjMention) -> list[ColorGroup]:
        """Colours of the members a plural target lists ("two houses, one white house ...", "and a
        red building"); "next to another car" is a neighbour, not a member."""
        w = self.words
        family = _family(t.cls)
        out: list[ColorGroup] = []
        for o in self.objs:
            if o.start <= t.head or o.cls not in family:
                continue
            e = o.start - 1
            while e >= 0 and o.start - e <= 8 and w[e] not in _ENUMERATORS:
                e -= 1
            if e < 0 or o.start - e > 8 or w[e] not in _ENUMERATORS:
                continue
            if w[e] in ("a", "an") and (e == 0 or w[e - 1] != "and"):
                continue
            lead = e - 1 if w[e] in ("a", "an", "other") else e
            while lead > 0 and w[lead - 1] in ("the", "and"):
                lead -= 1
            joined = w[e] in ("a", "an") and w[e - 1] == "and"
            if lead > 0 and w[lead - 1] not in (",", ".") and not joined:
                continue
            if any(x in LEFT_BOUNDARY for x in w[e + 1 : o.start]):
                continue
            self.members.add(o.head)
            out.extend(g for g in groups(w, e + 1, o.start) if g.part is None or g.part == "wall")
        return out

    # --- attributes -------------------------------------------------------------------------

    def attributes(self, t: ObjMention, roof: Sequence[Color]) -> dict[str, str]:
        w = self.words
        a, _ = sentence_of(self.sents, t.start)
        p = premodifier_start(w, t, a, self.heads - {t.head})
        mods = w[p : t.start]
        out: dict[str, str] = {}
        if roof:
            out["roof"] = ",".join(c.value for c in roof)
        for m in mods:
            if m in SIZE_WORDS and "size" not in out:
                out["size"] = SIZE_WORDS[m]
            if m in SHAPE_WORDS and "shape" not in out:
                out["shape"] = SHAPE_WORDS[m]
        text = " ".join(mods)
        if re.search(r"\bl ?- ?shaped\b", text):
            out["shape"] = "l_shaped"
        if t.lemma != t.cls.value and t.lemma in NOUNS:
            out["kind"] = t.lemma
        n = count_of(w, t, a)
        if n > 1:
            out["count"] = str(n)
        return out


def _after_intro(words: Sequence[str], a: int, b: int) -> int | None:
    for pattern in INTRO_PATTERNS:
        n = len(pattern)
        if a + n <= b and tuple(words[a : a + n]) == pattern:
            return a + n
    return None


def _family(cls: ObjectClass) -> frozenset[ObjectClass]:
    return VEHICLE_CLASSES if cls in VEHICLE_CLASSES else frozenset({cls})


_ENUMERATORS = frozenset({"one", "another", "other", "a", "an"})

_KNOWN = (
    set(NOUNS)
    | set(PARTS)
    | set(COLORS)
    | set(ISH)
    | LIGHTER
    | DARKER
    | COLOR_FILLERS
    | COLOR_JOINERS
    | DETERMINERS
    | set(NUMBER_WORDS)
    | set(ORDINALS)
    | set(SIZE_WORDS)
    | set(SHAPE_WORDS)
)


def _unknown_word(word: str) -> bool:
    return word.isalpha() and len(word) >= 3 and word not in _KNOWN and lemma(word) not in NOUNS
