"""Colour names with their frequencies (what the generator assigns) and base RGB (what the painter draws).

Car colours follow the UK fleet (grey, black, white and silver make up about two thirds; blue and
red most of the rest). The painter jitters every base colour per object and shades it, so a
detector cannot read a colour name off an exact RGB value.
"""

from __future__ import annotations

import numpy as np

from shared.schemas.vocab import Color

C = Color

CAR_COLORS: tuple[tuple[Color, float], ...] = (
    (C.GRAY, 0.19),
    (C.BLACK, 0.18),
    (C.WHITE, 0.17),
    (C.SILVER, 0.12),
    (C.BLUE, 0.13),
    (C.RED, 0.09),
    (C.DARK_RED, 0.03),
    (C.DARK_BLUE, 0.03),
    (C.GREEN, 0.02),
    (C.YELLOW, 0.01),
    (C.ORANGE, 0.01),
    (C.BROWN, 0.01),
    (C.LIGHT_BLUE, 0.01),
)
VAN_COLORS: tuple[tuple[Color, float], ...] = (
    (C.WHITE, 0.58),
    (C.SILVER, 0.1),
    (C.GRAY, 0.1),
    (C.BLUE, 0.08),
    (C.BLACK, 0.05),
    (C.RED, 0.05),
    (C.YELLOW, 0.02),
    (C.GREEN, 0.02),
)
HOUSE_ROOFS: tuple[tuple[Color, float], ...] = (
    (C.BROWN, 0.36),
    (C.RED, 0.2),
    (C.GRAY, 0.26),
    (C.BLACK, 0.1),
    (C.BEIGE, 0.08),
)
FLAT_ROOFS: tuple[tuple[Color, float], ...] = (
    (C.WHITE, 0.3),
    (C.GRAY, 0.42),
    (C.BLACK, 0.12),
    (C.BLUE, 0.06),
    (C.GREEN, 0.05),
    (C.BROWN, 0.05),
)
INDUSTRIAL_ROOFS: tuple[tuple[Color, float], ...] = (
    (C.GRAY, 0.4),
    (C.WHITE, 0.3),
    (C.BLUE, 0.12),
    (C.GREEN, 0.1),
    (C.BLACK, 0.08),
)

#: Base RGB of car paint / roof materials per colour name.
PAINT_RGB: dict[Color, tuple[int, int, int]] = {
    C.WHITE: (232, 232, 228),
    C.BLACK: (28, 29, 32),
    C.GRAY: (104, 106, 110),
    C.SILVER: (170, 173, 178),
    C.RED: (190, 30, 32),
    C.DARK_RED: (110, 18, 26),
    C.BLUE: (30, 70, 170),
    C.LIGHT_BLUE: (120, 170, 215),
    C.DARK_BLUE: (22, 34, 82),
    C.GREEN: (40, 110, 55),
    C.YELLOW: (225, 195, 40),
    C.ORANGE: (225, 120, 30),
    C.BROWN: (120, 78, 48),
    C.BEIGE: (196, 178, 140),
    C.PINK: (220, 140, 170),
    C.PURPLE: (100, 50, 130),
    C.GOLD: (190, 160, 70),
}
#: Roofs are duller than paint: tiles and felt, not lacquer.
ROOF_RGB: dict[Color, tuple[int, int, int]] = {
    C.BROWN: (128, 82, 60),
    C.RED: (160, 72, 52),
    C.GRAY: (112, 114, 118),
    C.BLACK: (48, 48, 52),
    C.BEIGE: (186, 166, 128),
    C.WHITE: (214, 214, 210),
    C.BLUE: (70, 100, 150),
    C.GREEN: (72, 112, 80),
}


def pick(rng: np.random.Generator, table: tuple[tuple[Color, float], ...]) -> Color:
    probs = np.array([p for _, p in table], dtype=np.float64)
    idx = int(rng.choice(len(table), p=probs / probs.sum()))
    return table[idx][0]


def color_words(color: Color | str) -> tuple[str, ...]:
    """Natural ways to write a colour name (the first is the canonical one)."""
    c = Color(color)
    words = {
        C.GRAY: ("gray", "grey"),
        C.DARK_RED: ("dark red", "dark-red"),
        C.DARK_BLUE: ("dark blue", "navy"),
        C.LIGHT_BLUE: ("light blue", "light-blue"),
    }
    return words.get(c, (c.value.replace("_", " "),))


#: Realistic tones per roof colour name (styles with ``roof_tones`` mix two of them per roof): clay and
#: concrete tiles for brown and red, slate and concrete greys, felt and bitumen blacks, painted metal.
ROOF_TONES: dict[Color, tuple[tuple[int, int, int], ...]] = {
    C.BROWN: ((128, 82, 60), (112, 72, 52), (142, 96, 70), (100, 70, 56), (150, 104, 76)),
    C.RED: ((160, 72, 52), (172, 88, 62), (146, 62, 48), (180, 98, 70), (136, 70, 58)),
    C.GRAY: ((112, 114, 118), (98, 100, 104), (126, 126, 124), (90, 92, 96), (134, 132, 128)),
    C.BLACK: ((48, 48, 52), (40, 42, 46), (58, 58, 60), (36, 38, 44)),
    C.BEIGE: ((186, 166, 128), (176, 158, 124), (196, 178, 142), (170, 150, 114)),
    C.WHITE: ((214, 214, 210), (222, 222, 218), (204, 206, 204), (228, 226, 218)),
    C.BLUE: ((70, 100, 150), (62, 90, 136), (84, 112, 158)),
    C.GREEN: ((72, 112, 80), (62, 100, 74), (86, 122, 90)),
}
