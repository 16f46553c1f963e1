"""Text clean-up and tokens for the instruction parser.

Crowd-worker text is messy (curly quotes, "onWalsall Road", "Ave.There", control characters from
copy-paste), and the instruction is untrusted input, so the parser only ever sees the normalised
form built here: NFKC, control characters removed, contractions expanded, possessive apostrophes
dropped ("Johnson's" → "johnsons"), glued words split, bounded length. Tokens keep their character
offsets so landmark mentions can be ordered by first appearance.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass

from shared.schemas.instruction import MAX_INSTRUCTION_CHARS

_QUOTES = str.maketrans({"\u2018": "'", "\u2019": "'", "\u201a": "'", "\u2032": "'", "`": "'", "\u00b4": "'"})
_CONTRACTIONS = re.compile(r"\b(it|there|that|what|here|he|she|this)'s\b", re.IGNORECASE)
_ARE = re.compile(r"\b(you|we|they)'re\b", re.IGNORECASE)
_APOSTROPHE_IN_WORD = re.compile(r"(?<=[A-Za-z])'(?=[A-Za-z])|(?<=[A-Za-z]s)'(?=\s|$|[^\w])")
_GLUED_CASE = re.compile(r"(?<=[a-z])(?=[A-Z][a-z])")  # "onWalsall" → "on Walsall" (not "McDonald")
_GLUED_STOP = re.compile(r"(?<=[a-z])\.(?=[A-Z])")  # "Ave.There" → "Ave. There"
_TOKEN = re.compile(r"[a-z0-9]+|[^\sa-z0-9]")
_SPACES = re.compile(r"\s+")
_CAMEL_KEEP = re.compile(r"\bMc(?=[A-Z])|\bMac(?=[A-Z])")

SENTENCE_END = frozenset({".", "!", "?", ";"})


@dataclass(frozen=True, slots=True)
class Token:
    text: str  # lower-case
    start: int  # offset in the normalised text
    end: int

    @property
    def is_word(self) -> bool:
        return self.text[0].isalnum()


def _strip_controls(text: str) -> str:
    out = []
    for ch in text:
        cat = unicodedata.category(ch)
        if cat in ("Cc", "Cf", "Cs", "Co", "Cn"):
            out.append(" ")
        else:
            out.append(ch)
    return "".join(out)


def normalize(text: str, limit: int = MAX_INSTRUCTION_CHARS) -> str:
    """The parser's view of an instruction (bounded; never raises on any ``str``)."""
    text = unicodedata.normalize("NFKC", text[: limit * 2])[:limit]
    text = _strip_controls(text).translate(_QUOTES)
    text = _CONTRACTIONS.sub(lambda m: f"{m.group(1)} is", text)
    text = _ARE.sub(lambda m: f"{m.group(1)} are", text)
    text = _APOSTROPHE_IN_WORD.sub("", text).replace("&", " and ")
    text = _GLUED_STOP.sub(". ", text)
    # Keep "McDonald" glued ("mc donalds" is matched by concatenation anyway).
    text = _CAMEL_KEEP.sub(lambda m: m.group(0) + "\u0000", text)
    text = _GLUED_CASE.sub(" ", text).replace("\u0000", "")
    return _SPACES.sub(" ", text).strip()


def tokenize(text: str) -> list[Token]:
    """Lower-case word and punctuation tokens of already normalised text."""
    low = text.lower()
    return [Token(m.group(0), m.start(), m.end()) for m in _TOKEN.finditer(low)]


def sentences(tokens: list[Token]) -> list[tuple[int, int]]:
    """(start, end) token index ranges of the sentences."""
    out: list[tuple[int, int]] = []
    start = 0
    for i, tok in enumerate(tokens):
        if tok.text in SENTENCE_END:
            if i > start:
                out.append((start, i))
            start = i + 1
    if start < len(tokens):
        out.append((start, len(tokens)))
    return out


def compact(words: list[str] | tuple[str, ...]) -> str:
    """Words glued together: "mc donalds" and "McDonald's" both become "mcdonalds"."""
    return "".join(words)


def name_words(name: str) -> tuple[str, ...]:
    """The words of a landmark name, normalised like instruction text."""
    return tuple(t.text for t in tokenize(normalize(name, 200)) if t.is_word)
