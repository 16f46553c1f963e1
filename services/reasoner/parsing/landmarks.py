"""Grounding landmark mentions to the given landmark names, typo- and case-tolerant.

Three kinds of evidence, strongest first (overlapping mentions keep the strongest):

* **full** — a run of words that spells the whole name, compared with spaces removed, so
  "mc donalds", "McDonalds's" and "One-Stop" match "McDonald's" and "One Stop";
* **core** — the name's distinctive words (generic ones such as road/avenue/building removed) in any
  order, each fuzzily matched: "Johnson's Master Apparel", "Teddington Road", "Clevedon avenue";
* **word** — one distinctive word that no other landmark shares, next to a name-like word
  ("the Probation building").

Unlike the reference code (nearest Levenshtein name, always returning *something*), a mention must
clear a similarity threshold, so text without a landmark grounds to nothing.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import pairwise

import numpy as np
from rapidfuzz import process
from rapidfuzz.distance import OSA, Indel, JaroWinkler, Levenshtein

from services.reasoner.parsing.lexicon import COMPOUNDS, NOUNS, lemma
from services.reasoner.parsing.name_words import COMMON_WORDS, GENERIC_NAME_WORDS, ROAD_SUFFIXES
from services.reasoner.parsing.text import Token, compact, name_words, normalize, tokenize

WORD_MIN = 0.85
PREFILTER_ABOVE = 40  # name lists longer than this are pre-filtered by word similarity
PREFILTER_MIN = 0.8  # below WORD_MIN: a name is only dropped when it could not match anyway
_JOINERS = frozenset({"-", "."})  # word similarity for a fuzzy word match
FULL_MIN = 0.86  # whole-name similarity (spaces removed)


SHORT_TYPO = 0.86  # a four-letter name with one slip ("Alid", "Spaar" for Aldi, Spar): just above WORD_MIN


def word_similarity(text_word: str, name_word: str) -> float:
    """Similarity of a text word to a name word; short words and acronyms must match exactly, except
    that a four-letter word may carry one slip (a swap, a doubled or a dropped letter) that keeps its
    first letter — :meth:`LandmarkGrounder._single_ok` then also wants it capitalised or name-like."""
    if text_word == name_word:
        return 1.0
    if len(name_word) == 4 and len(text_word) in (4, 5) and text_word[0] == name_word[0] and text_word.isalpha():
        return SHORT_TYPO if OSA.distance(text_word, name_word) == 1 and len(set(text_word)) >= 3 else 0.0
    if len(name_word) <= 4 or len(text_word) <= 3 or text_word[0] != name_word[0]:
        return 0.0
    if not 0.7 <= len(text_word) / len(name_word) <= 1.4:
        return 0.0
    return max(
        JaroWinkler.normalized_similarity(text_word, name_word), Indel.normalized_similarity(text_word, name_word)
    )


@dataclass(frozen=True, slots=True)
class Mention:
    name: str
    start: int  # token index, inclusive
    end: int  # token index, exclusive
    score: float
    kind: str  # "full" | "core" | "word"


@dataclass(slots=True)
class _Name:
    name: str
    words: tuple[str, ...]
    glued: str
    core: tuple[str, ...]
    unique: set[str] = field(default_factory=set)


@lru_cache(maxsize=65536)
def is_road_name(name: str) -> bool:
    """Road-like by its last word (used when no landmark category is known)."""
    words = name_words(name)
    return bool(words) and words[-1] in ROAD_SUFFIXES


class LandmarkGrounder:
    """Finds mentions of a fixed set of landmark names in tokenised text."""

    def __init__(self, names: Iterable[str]) -> None:
        self.names: list[_Name] = []
        seen: set[str] = set()
        for name in names:
            if name in seen:
                continue
            seen.add(name)
            words = name_words(name)
            if not words:
                continue
            core = tuple(w for w in words if w not in GENERIC_NAME_WORDS)
            self.names.append(_Name(name, words, compact(words), core))
        self._mark_unique_words()
        self._vocab = sorted({w for n in self.names for w in n.core} | {n.glued for n in self.names})
        #: Every word of every name (the parser's typo repair leaves these alone).
        self.name_words = frozenset(w for n in self.names for w in n.words)

    def _mark_unique_words(self) -> None:
        owners: dict[str, set[str]] = {}
        for n in self.names:
            for w in n.core:
                owners.setdefault(w, set()).add(n.name)
        # Similar words share a first letter (word_similarity demands it): compare within buckets,
        # vectorised, so thousands of names cost milliseconds rather than a quadratic Python loop.
        buckets: dict[str, list[str]] = {}
        for w in owners:
            if len(w) >= 5 and w not in COMMON_WORDS:  # shorter words are never "unique" evidence
                buckets.setdefault(w[0], []).append(w)
        rivals: dict[str, set[str]] = {}
        for words in buckets.values():
            sims = process.cdist(words, words, scorer=JaroWinkler.normalized_similarity, workers=1)
            for i, j in zip(*np.nonzero(sims >= WORD_MIN - 0.1), strict=True):
                if word_similarity(words[j], words[i]) >= WORD_MIN:
                    rivals.setdefault(words[i], set()).update(owners[words[j]])
        sole: dict[str, str] = {}
        for words in buckets.values():
            for w in words:
                if len(owners[w]) == 1 and rivals.get(w, set()) <= owners[w]:
                    sole[w] = next(iter(owners[w]))
        for n in self.names:
            n.unique.update(w for w in n.core if sole.get(w) == n.name)

    # --- matching ---------------------------------------------------------------------------

    def find(self, tokens: Sequence[Token], original: str = "") -> list[Mention]:
        """Mentions in order of appearance, one per landmark (its first)."""
        first: dict[str, Mention] = {}
        for m in self.all_mentions(tokens, original):
            first.setdefault(m.name, m)
        return sorted(first.values(), key=lambda m: m.start)

    def all_mentions(self, tokens: Sequence[Token], original: str = "") -> list[Mention]:
        """Every non-overlapping mention (a landmark may appear several times), left to right."""
        # Hyphens and abbreviation dots join name words ("One-Stop", "St. Mary's"): leave them out.
        idx = [i for i, t in enumerate(tokens) if t.text not in _JOINERS]
        seq = [tokens[i] for i in idx]
        words = [t.text if t.is_word else "" for t in seq]
        cands: list[Mention] = []
        for n in self._plausible(words):
            cands.extend(self._full(n, words))
            cands.extend(self._core(n, words, seq, original))
            cands.extend(self._word(n, words))
        kept: list[Mention] = []
        used: set[int] = set()
        for m in sorted(cands, key=lambda m: (-m.score, -(m.end - m.start), m.start)):
            span = set(range(m.start, m.end))
            if not span & used:
                kept.append(Mention(m.name, idx[m.start], idx[m.end - 1] + 1, m.score, m.kind))
                used |= span
        return sorted(kept, key=lambda m: m.start)

    def _plausible(self, words: list[str]) -> list[_Name]:
        """The names worth matching: all of a short list; of a long one (a map's thousands of
        priors), those with a word close to a text word or to two text words glued together."""
        if len(self.names) <= PREFILTER_ABOVE:
            return self.names
        present = sorted({w for w in words if w} | {a + b for a, b in pairwise(words) if a and b})
        if not present or not self._vocab:
            return []
        sims = process.cdist(self._vocab, present, scorer=JaroWinkler.normalized_similarity, workers=1)
        close = {self._vocab[i] for i in np.nonzero(sims.max(axis=1) >= PREFILTER_MIN)[0]}
        return [
            n
            for n in self.names
            if not n.core or n.glued in close or close.issuperset(n.core) or close.intersection(n.unique)
        ]

    def _full(self, n: _Name, words: list[str]) -> Iterable[Mention]:
        k = len(n.words)
        first = n.glued[0]
        for i, w in enumerate(words):
            if not w or w[0] != first:
                continue
            best: tuple[float, int] | None = None
            for size in range(max(1, k - 1), k + 2):
                window = words[i : i + size]
                if len(window) < size or not all(window):
                    break
                glued = compact(window)
                if len(n.glued) < 5:
                    score = 1.0 if glued == n.glued else 0.0
                else:
                    score = Levenshtein.normalized_similarity(glued, n.glued)
                if score >= FULL_MIN and (best is None or score > best[0]):
                    best = (score, size)
            if best is not None:
                yield Mention(n.name, i, i + best[1], 2.0 + best[0], "full")

    def _core(self, n: _Name, words: list[str], tokens: Sequence[Token], original: str) -> Iterable[Mention]:
        core = n.core
        if not core:
            return
        size = len(core)
        for i in range(len(words) - size + 1):
            window = words[i : i + size]
            if not all(window):
                continue
            score = _match_set(window, core)
            if score is None:
                continue
            if size == 1 and not self._single_ok(window[0], core[0], i, words, tokens, original):
                continue
            # Stretch over the generic words of the name that follow ("Teddington Grove road").
            end = i + size
            while end < len(words) and words[end] in n.words and words[end] in GENERIC_NAME_WORDS:
                end += 1
            yield Mention(n.name, i, end, 1.0 + score, "core")

    def _single_ok(
        self, text_word: str, name_word: str, i: int, words: list[str], tokens: Sequence[Token], original: str
    ) -> bool:
        if text_word in COMMON_WORDS and text_word != name_word:
            return False
        if len(name_word) <= 4:  # an acronym or short name: exact (or one slip) and name-like
            return _name_like_next(words, i + 1) or _capitalised(tokens[i], original)
        if _name_like_next(words, i + 1) or _capitalised(tokens[i], original):
            return True
        return len(name_word) >= 7 and text_word not in COMMON_WORDS

    def _word(self, n: _Name, words: list[str]) -> Iterable[Mention]:
        for i, w in enumerate(words):
            if not w or w in COMMON_WORDS:
                continue
            for u in n.unique:
                s = word_similarity(w, u)
                need = 0.9 if len(u) < 8 else WORD_MIN
                if s >= need and (_name_like_next(words, i + 1) or (i > 0 and words[i - 1] == "the")):
                    yield Mention(n.name, i, i + 1, 0.5 + s, "word")
                    break

    # --- single names -----------------------------------------------------------------------

    def resolve(self, text: str) -> str | None:
        """The landmark a free-text name refers to (an LLM's or a sub-goal's), or None."""
        key = text.strip().lower()
        for n in self.names:
            if n.name.lower() == key:
                return n.name
        glued = compact(name_words(text))
        if glued:
            best = max(
                ((Levenshtein.normalized_similarity(glued, n.glued), n.name) for n in self.names),
                default=(0.0, ""),
            )
            if best[0] >= FULL_MIN:
                return best[1]
        norm = normalize(text, 400)
        found = self.find(tokenize(norm), norm)
        return found[0].name if found else None


def _match_set(window: list[str], core: tuple[str, ...]) -> float | None:
    """Mean similarity when every core word matches a distinct window word (any order), else None."""
    free = list(range(len(window)))
    total = 0.0
    for cw in core:
        best_j, best_s = -1, 0.0
        for j in free:
            s = word_similarity(window[j], cw)
            if s > best_s:
                best_j, best_s = j, s
        if best_j < 0 or best_s < WORD_MIN:
            return None
        free.remove(best_j)
        total += best_s
    return total / len(core)


def _name_like_next(words: list[str], i: int) -> bool:
    if i >= len(words):
        return False
    w = words[i]
    nxt = words[i + 1] if i + 1 < len(words) else ""
    return w in GENERIC_NAME_WORDS or lemma(w) in NOUNS or (w, nxt) in COMPOUNDS or w in ROAD_SUFFIXES


def _capitalised(token: Token, original: str) -> bool:
    return bool(original) and token.start < len(original) and original[token.start].isupper()
