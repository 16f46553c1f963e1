"""Colour kinship: which colour names a detector or a description may confuse.

Merging treats related colours as compatible (a car seen "red" from one pose and "dark red" from
another is one car) and query relaxation widens a colour to its relatives before dropping it.
"""

from __future__ import annotations

from shared.schemas.vocab import Color

_PAIRS: tuple[tuple[Color, Color], ...] = (
    (Color.WHITE, Color.SILVER),
    (Color.WHITE, Color.BEIGE),
    (Color.SILVER, Color.GRAY),
    (Color.GRAY, Color.BLACK),
    (Color.RED, Color.DARK_RED),
    (Color.RED, Color.ORANGE),
    (Color.RED, Color.PINK),
    (Color.DARK_RED, Color.BROWN),
    (Color.DARK_RED, Color.PURPLE),
    (Color.ORANGE, Color.YELLOW),
    (Color.ORANGE, Color.BROWN),
    (Color.YELLOW, Color.GOLD),
    (Color.GOLD, Color.BEIGE),
    (Color.BROWN, Color.BEIGE),
    (Color.BLUE, Color.LIGHT_BLUE),
    (Color.BLUE, Color.DARK_BLUE),
    (Color.DARK_BLUE, Color.BLACK),
    (Color.DARK_BLUE, Color.PURPLE),
    (Color.PINK, Color.PURPLE),
    (Color.GREEN, Color.DARK_BLUE),
)

RELATED: dict[Color, frozenset[Color]] = {
    c: frozenset({c} | {b for a, b in _PAIRS if a is c} | {a for a, b in _PAIRS if b is c}) for c in Color
}


def related(a: Color, b: Color) -> bool:
    """True when ``a`` and ``b`` are the same colour or neighbours."""
    return b in RELATED[a]


def family(c: Color) -> frozenset[Color]:
    """``c`` and its neighbours."""
    return RELATED[c]
