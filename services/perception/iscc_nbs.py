"""The ISCC–NBS centroid colours, and how each of their names maps onto :class:`Color`.

Source: K. L. Kelly and D. B. Judd, *Color: Universal Language and Dictionary of Names*, NBS Special
Publication 440 (1976) — the 267 colour-name blocks of the Inter-Society Color Council – National
Bureau of Standards system and the Munsell notation of each block's centroid. The sRGB values below
are those centroids converted to sRGB (D65), as circulated with the system (e.g. the table in the
"ISCC–NBS system" article of Wikipedia, after Centore's Munsell renotation); ``Black`` is the
published #222222. "Deep yellowish pink" is E66761 (a coral pink: some copies carry the typo E66721,
an orange).

The ISCC–NBS names are *surface* colours (paint, tiles, felt) under daylight, which is what a roof or
a car is; screen-colour lists (CSS/X11) put the basic names at the gamut's corners instead.

Mapping onto the project's vocabulary (:func:`vocabulary_name`), from the name and the centroid's
lightness L* only:

* neutrals (``… white``, ``… gray``, ``… black``, whatever the tint): white → WHITE, black → BLACK,
  a gray → SILVER when L* ≥ 65 (the light gray of silver paint), else GRAY;
* the hue term (the last word, after the modifiers vivid, brilliant, strong, deep, very, light,
  moderate, dark, pale, grayish, blackish): pink → PINK, red → RED, orange → ORANGE, brown → BROWN,
  yellow → YELLOW, olive / green → GREEN, blue → BLUE, violet / purple → PURPLE;
* reds and blues split by the modifiers: deep, dark and blackish ones → DARK_RED / DARK_BLUE; light,
  pale and brilliant blues → LIGHT_BLUE; a red with L* ≥ 60 is a PINK (light grayish red);
* deep and dark reddish orange (L* < 50: terracotta) and strong and deep reddish brown (brick,
  maroon) → RED / DARK_RED, as English names tiles and bricks ("red-tiled roofs", "red brick");
* yellows and orange yellows that are deep, moderate or dark (ochre, old gold) → GOLD;
  pale or grayish yellows and yellowish browns, light yellowish browns (tan) and brownish pink
  (L* ≥ 60) → BEIGE.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from shared.schemas.vocab import Color

#: ``RRGGBB name`` per ISCC–NBS centroid, in the order of the system's block numbers (1–267).
_TABLE = """
FFB5BA vivid pink
EA9399 strong pink
E4717A deep pink
F9CCCA light pink
DEA5A4 moderate pink
C08081 dark pink
EAD8D7 pale pink
C4AEAD grayish pink
EAE3E1 pinkish white
C1B6B3 pinkish gray
BE0032 vivid red
BC3F4A strong red
841B2D deep red
5C0923 very deep red
AB4E52 moderate red
722F37 dark red
3F1728 very dark red
AD8884 light grayish red
905D5D grayish red
543D3F dark grayish red
2E1D21 blackish red
8F817F reddish gray
5C504F dark reddish gray
282022 reddish black
FFB7A5 vivid yellowish pink
F99379 strong yellowish pink
E66761 deep yellowish pink
F4C2C2 light yellowish pink
D9A6A9 moderate yellowish pink
C48379 dark yellowish pink
ECD5C5 pale yellowish pink
C7ADA3 grayish yellowish pink
C2AC99 brownish pink
E25822 vivid reddish orange
D9603B strong reddish orange
AA381E deep reddish orange
CB6D51 moderate reddish orange
9E4732 dark reddish orange
B4745E grayish reddish orange
882D17 strong reddish brown
56070C deep reddish brown
A87C6D light reddish brown
79443B moderate reddish brown
3E1D1E dark reddish brown
977F73 light grayish reddish brown
674C47 grayish reddish brown
43302E dark grayish reddish brown
F38400 vivid orange
FD943F brilliant orange
ED872D strong orange
BE6516 deep orange
FAB57F light orange
D99058 moderate orange
AE6938 brownish orange
80461B strong brown
593319 deep brown
A67B5B light brown
6F4E37 moderate brown
422518 dark brown
958070 light grayish brown
635147 grayish brown
3E322C dark grayish brown
8E8279 light brownish gray
5B504F brownish gray
28201C brownish black
F6A600 vivid orange yellow
FFC14F brilliant orange yellow
EAA221 strong orange yellow
C98500 deep orange yellow
FBC97F light orange yellow
E3A857 moderate orange yellow
BE8A3D dark orange yellow
FAD6A5 pale orange yellow
996515 strong yellowish brown
654522 deep yellowish brown
C19A6B light yellowish brown
826644 moderate yellowish brown
4B3621 dark yellowish brown
AE9B82 light grayish yellowish brown
7E6D5A grayish yellowish brown
483C32 dark grayish yellowish brown
F3C300 vivid yellow
FADA5E brilliant yellow
D4AF37 strong yellow
AF8D13 deep yellow
F8DE7E light yellow
C9AE5D moderate yellow
AB9144 dark yellow
F3E5AB pale yellow
C2B280 grayish yellow
A18F60 dark grayish yellow
F0EAD6 yellowish white
BFB8A5 yellowish gray
967117 light olive brown
6C541E moderate olive brown
3B3121 dark olive brown
DCD300 vivid greenish yellow
E9E450 brilliant greenish yellow
BEB72E strong greenish yellow
9B9400 deep greenish yellow
EAE679 light greenish yellow
B9B459 moderate greenish yellow
98943E dark greenish yellow
EBE8A4 pale greenish yellow
B9B57D grayish greenish yellow
867E36 light olive
665D1E moderate olive
403D21 dark olive
8C8767 light grayish olive
5B5842 grayish olive
363527 dark grayish olive
8A8776 light olive gray
57554C olive gray
25241D olive black
8DB600 vivid yellow green
BDDA57 brilliant yellow green
7E9F2E strong yellow green
467129 deep yellow green
C9DC89 light yellow green
8A9A5B moderate yellow green
DADFB7 pale yellow green
8F9779 grayish yellow green
404F00 strong olive green
232F00 deep olive green
4A5D23 moderate olive green
2B3D26 dark olive green
515744 grayish olive green
31362B dark grayish olive green
27A64C vivid yellowish green
83D37D brilliant yellowish green
44944A strong yellowish green
00622D deep yellowish green
003118 very deep yellowish green
B6E5AF very light yellowish green
93C592 light yellowish green
679267 moderate yellowish green
355E3B dark yellowish green
173620 very dark yellowish green
008856 vivid green
3EB489 brilliant green
007959 strong green
00543D deep green
8ED1B2 very light green
6AAB8E light green
3B7861 moderate green
1B4D3E dark green
1C352D very dark green
C7E6D7 very pale green
8DA399 pale green
5E716A grayish green
3A4B47 dark grayish green
1A2421 blackish green
DFEDE8 greenish white
B2BEB5 light greenish gray
7D8984 greenish gray
4E5755 dark greenish gray
1E2321 greenish black
008882 vivid bluish green
00A693 brilliant bluish green
007A74 strong bluish green
00443F deep bluish green
96DED1 very light bluish green
66ADA4 light bluish green
317873 moderate bluish green
004B49 dark bluish green
002A29 very dark bluish green
0085A1 vivid greenish blue
239EBA brilliant greenish blue
007791 strong greenish blue
2E8495 deep greenish blue
9CD1DC very light greenish blue
66AABC light greenish blue
367588 moderate greenish blue
004958 dark greenish blue
002E3B very dark greenish blue
00A1C2 vivid blue
4997D0 brilliant blue
0067A5 strong blue
00416A deep blue
A1CAF1 very light blue
70A3CC light blue
436B95 moderate blue
00304E dark blue
BCD4E6 very pale blue
91A3B0 pale blue
536878 grayish blue
36454F dark grayish blue
202830 blackish blue
E9E9ED bluish white
B4BCC0 light bluish gray
81878B bluish gray
51585E dark bluish gray
202428 bluish black
30267A vivid purplish blue
6C79B8 brilliant purplish blue
545AA7 strong purplish blue
272458 deep purplish blue
B3BCE2 very light purplish blue
8791BF light purplish blue
4E5180 moderate purplish blue
252440 dark purplish blue
C0C8E1 very pale purplish blue
8C92AC pale purplish blue
4C516D grayish purplish blue
9065CA vivid violet
7E73B8 brilliant violet
604E97 strong violet
32174D deep violet
DCD0FF very light violet
8C82B6 light violet
604E81 moderate violet
2F2140 dark violet
C4C3DD very pale violet
9690AB pale violet
554C69 grayish violet
9A4EAE vivid purple
D399E6 brilliant purple
875692 strong purple
602F6B deep purple
401A4C very deep purple
D5BADB very light purple
B695C0 light purple
86608E moderate purple
563C5C dark purple
301934 very dark purple
D6CADD very pale purple
AA98A9 pale purple
796878 grayish purple
50404D dark grayish purple
291E29 blackish purple
E8E3E5 purplish white
BFB9BD light purplish gray
8B8589 purplish gray
5D555B dark purplish gray
242124 purplish black
870074 vivid reddish purple
9E4F88 strong reddish purple
702963 deep reddish purple
54194E very deep reddish purple
B784A7 light reddish purple
915C83 moderate reddish purple
5D3954 dark reddish purple
341731 very dark reddish purple
AA8A9E pale reddish purple
836479 grayish reddish purple
FFC8D6 brilliant purplish pink
E68FAC strong purplish pink
DE6FA1 deep purplish pink
EFBBCC light purplish pink
D597AE moderate purplish pink
C17E91 dark purplish pink
E8CCD7 pale purplish pink
C3A6B1 grayish purplish pink
CE4676 vivid purplish red
B3446C strong purplish red
78184A deep purplish red
54133B very deep purplish red
A8516E moderate purplish red
673147 dark purplish red
38152C very dark purplish red
AF868E light grayish purplish red
915F6D grayish purplish red
F2F3F4 white
B9B8B5 light gray
848482 medium gray
555555 dark gray
222222 black
"""

_MODIFIERS = frozenset(
    {"vivid", "brilliant", "strong", "deep", "very", "light", "moderate", "dark", "pale", "grayish", "blackish"}
)
_HUES: dict[str, Color] = {
    "pink": Color.PINK,
    "red": Color.RED,
    "orange": Color.ORANGE,
    "brown": Color.BROWN,
    "yellow": Color.YELLOW,
    "olive": Color.GREEN,
    "green": Color.GREEN,
    "blue": Color.BLUE,
    "violet": Color.PURPLE,
    "purple": Color.PURPLE,
}
_DARK = frozenset({"deep", "dark", "blackish"})  # "very deep", "very dark", "dark grayish" included
_LIGHT = frozenset({"light", "pale", "brilliant"})  # "very light", "very pale" included
_GOLDEN = frozenset({"deep", "moderate", "dark"})
_BEIGE = frozenset({"pale", "grayish"})


def vocabulary_name(name: str, lightness: float) -> Color:
    """The vocabulary colour of the ISCC–NBS block ``name`` whose centroid has L* ``lightness``."""
    words = name.split()
    last = words[-1]
    if last == "white":
        return Color.WHITE
    if last == "black":
        return Color.BLACK
    if last == "gray":
        return Color.SILVER if lightness >= 65.0 else Color.GRAY
    mods = {w for w in words if w in _MODIFIERS}
    hue = [w for w in words if w not in _MODIFIERS]
    base = _HUES[hue[-1]]
    if hue == ["reddish", "brown"] and mods & {"strong", "deep"}:
        base = Color.RED  # brick and tile: "red brick", "red-tiled roofs"
    if base is Color.RED:
        return Color.DARK_RED if mods & _DARK else Color.PINK if lightness >= 60.0 else Color.RED
    if base is Color.BLUE:
        return Color.DARK_BLUE if mods & _DARK else Color.LIGHT_BLUE if mods & _LIGHT else Color.BLUE
    if base is Color.ORANGE and hue[0] == "reddish" and lightness < 50.0:
        return Color.RED
    beige_hue = hue in (["yellow"], ["orange", "yellow"], ["greenish", "yellow"], ["yellowish", "brown"])
    tan = hue == ["yellowish", "brown"] and "light" in mods
    if (beige_hue and (mods & _BEIGE or tan) and lightness >= 60.0) or hue == ["brownish", "pink"]:
        return Color.BEIGE
    if hue in (["yellow"], ["orange", "yellow"]) and mods & _GOLDEN:
        return Color.GOLD
    return base


def srgb_table() -> tuple[tuple[str, ...], NDArray[np.uint8]]:
    """(names, N×3 uint8 sRGB) of the 267 centroids."""
    rows = [line.split(" ", 1) for line in _TABLE.strip().splitlines()]
    rgb = np.array([[int(h[i : i + 2], 16) for i in (0, 2, 4)] for h, _ in rows], dtype=np.uint8)
    return tuple(n for _, n in rows), rgb
