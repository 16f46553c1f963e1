"""Word lists of an object's look: colour names and the words around them, sizes, shapes. Split from
:mod:`.lexicon` (grown from the same texts)."""

from __future__ import annotations

from shared.schemas.vocab import Color

COLORS: dict[str, Color] = {
    "white": Color.WHITE,
    "black": Color.BLACK,
    "gray": Color.GRAY,
    "grey": Color.GRAY,
    "silver": Color.SILVER,
    "silvery": Color.SILVER,
    "red": Color.RED,
    "maroon": Color.DARK_RED,
    "burgundy": Color.DARK_RED,
    "crimson": Color.RED,
    "scarlet": Color.RED,
    "blue": Color.BLUE,
    "turquoise": Color.LIGHT_BLUE,
    "teal": Color.LIGHT_BLUE,
    "aqua": Color.LIGHT_BLUE,
    "cyan": Color.LIGHT_BLUE,
    "navy": Color.DARK_BLUE,
    "green": Color.GREEN,
    "lime": Color.GREEN,
    "olive": Color.GREEN,
    "yellow": Color.YELLOW,
    "orange": Color.ORANGE,
    "brown": Color.BROWN,
    "tan": Color.BEIGE,
    "beige": Color.BEIGE,
    "cream": Color.BEIGE,
    "khaki": Color.BEIGE,
    "pink": Color.PINK,
    "purple": Color.PURPLE,
    "violet": Color.PURPLE,
    "lilac": Color.PURPLE,
    "gold": Color.GOLD,
    "golden": Color.GOLD,
}

#: "-ish" colours: dropped when another colour follows ("grayish brown" → brown).
ISH: dict[str, Color] = {
    "reddish": Color.RED,
    "brownish": Color.BROWN,
    "greyish": Color.GRAY,
    "grayish": Color.GRAY,
    "bluish": Color.BLUE,
    "blueish": Color.BLUE,
    "greenish": Color.GREEN,
    "yellowish": Color.YELLOW,
    "whitish": Color.WHITE,
    "blackish": Color.BLACK,
    "pinkish": Color.PINK,
    "purplish": Color.PURPLE,
    "orangish": Color.ORANGE,
    "silverish": Color.SILVER,
}

LIGHTER = frozenset({"light", "pale", "sky", "baby", "powder"})
DARKER = frozenset({"dark", "deep", "navy", "wine", "blood"})
#: Words that may sit inside a colour phrase without meaning anything ("very light bright blue").
COLOR_FILLERS = frozenset(
    {"very", "bright", "brick", "royal", "colored", "coloured", "color", "colour", "half", "mostly", "mainly", "partly"}
)
COLOR_JOINERS = frozenset({"and", "or", "/", ",", "-", "&", "+"})

SIZE_WORDS: dict[str, str] = {
    "large": "large",
    "big": "large",
    "huge": "large",
    "giant": "large",
    "massive": "large",
    "long": "large",
    "tall": "large",
    "small": "small",
    "little": "small",
    "tiny": "small",
    "short": "small",
    "narrow": "small",
}
SHAPE_WORDS: dict[str, str] = {
    "rectangular": "rectangular",
    "rectangle": "rectangular",
    "rectangularly": "rectangular",
    "square": "square",
    "triangular": "triangular",
    "triangle": "triangular",
    "round": "round",
    "circular": "round",
    "oval": "round",
    "curved": "round",
    "long": "long",
}
