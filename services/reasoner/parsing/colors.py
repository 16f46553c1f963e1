"""Colour phrases → the shared colour vocabulary, and which part of an object they describe.

"multi-colored white and blue" → [white, blue]; "dark gray or black" → [gray, black]; "grayish
brown" → [brown] (an "-ish" colour before another colour only shades it); "light bright blue" →
[light_blue]; "blue green" → [light_blue] (turquoise); "brick red" → [red]; "maroon" → [dark_red].
A colour group followed by a part word ("gray roof", "white-roofed", "red-walled") belongs to that
part; see :data:`~services.reasoner.parsing.lexicon.PARTS`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from services.reasoner.parsing.attribute_words import COLOR_FILLERS, COLOR_JOINERS, COLORS, DARKER, ISH, LIGHTER
from services.reasoner.parsing.lexicon import PARTS
from shared.schemas.vocab import Color

_LIGHT = {Color.BLUE: Color.LIGHT_BLUE}
_DARK = {Color.BLUE: Color.DARK_BLUE, Color.RED: Color.DARK_RED}


@dataclass(frozen=True, slots=True)
class ColorGroup:
    colors: tuple[Color, ...]
    start: int  # token index of the first word of the group
    end: int  # exclusive
    part: str | None  # "roof", "wall", ... when the group describes a part


def is_color_start(words: Sequence[str], i: int) -> bool:
    return _term(words, i)[0] is not None


def _term(words: Sequence[str], i: int) -> tuple[Color | None, int]:
    """One colour term at ``i``: (colour, index after it) or (None, i)."""
    j = i
    shade: str | None = None
    while j < len(words) and (
        words[j] in COLOR_FILLERS or words[j] in LIGHTER or words[j] in DARKER or (words[j] == "-" and shade)
    ):
        w = words[j]
        if w in LIGHTER:
            shade = "light"
        elif w in DARKER:
            shade = "dark"
            if w == "navy" and (j + 1 >= len(words) or words[j + 1] not in COLORS):
                return Color.DARK_BLUE, j + 1
        j += 1
        if j - i > 3:
            return None, i
    if j >= len(words):
        return None, i
    w = words[j]
    if w in ISH:
        k = j + 1
        while k < len(words) and words[k] in ("-", *COLOR_FILLERS):
            k += 1
        nxt, after = _term(words, k) if k < len(words) else (None, k)
        if nxt is not None:
            return nxt, after
        return ISH[w], j + 1
    base = COLORS.get(w)
    if base is None:
        return None, i
    j += 1
    # "blue green" / "blue-green" (no "and") is turquoise.
    if base is Color.BLUE and j < len(words):
        k = j + 1 if words[j] == "-" and j + 1 < len(words) else j
        if words[k] == "green":
            return Color.LIGHT_BLUE, k + 1
    if shade == "light":
        base = _LIGHT.get(base, base)
    elif shade == "dark":
        base = _DARK.get(base, base)
    while j < len(words) and words[j] in ("colored", "coloured"):
        j += 1
    return base, j


def groups(words: Sequence[str], start: int = 0, end: int | None = None) -> list[ColorGroup]:
    """Colour groups in ``words[start:end]`` with the part each one describes, left to right."""
    stop = len(words) if end is None else min(end, len(words))
    out: list[ColorGroup] = []
    i = start
    while i < stop:
        colour, j = _term(words, i)
        if colour is None:
            i += 1
            continue
        found = [colour]
        g_start = i
        while j < stop:
            k = j
            while k < stop and words[k] in COLOR_JOINERS:
                k += 1
            nxt, after = _term(words, k) if k < stop else (None, k)
            if nxt is None:
                break
            found.append(nxt)
            j = after
        part = _part_after(words, j, stop)
        out.append(ColorGroup(tuple(dict.fromkeys(found)), g_start, j, part))
        i = j
    return out


def _part_after(words: Sequence[str], j: int, stop: int) -> str | None:
    k = j
    while k < stop and words[k] in ("-", "colored", "coloured"):
        k += 1
    if k < stop and words[k] in PARTS:
        return PARTS[words[k]]
    return None


def body_colors(found: Sequence[ColorGroup]) -> list[Color]:
    """Colours of the object itself (not of its roof, doors, trim ...)."""
    out: list[Color] = []
    for g in found:
        if g.part is None or g.part == "wall":
            out.extend(g.colors)
    return list(dict.fromkeys(out))


def part_colors(found: Sequence[ColorGroup], part: str) -> list[Color]:
    out: list[Color] = []
    for g in found:
        if g.part == part:
            out.extend(g.colors)
    return list(dict.fromkeys(out))
