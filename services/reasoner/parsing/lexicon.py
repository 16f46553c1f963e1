"""Word lists of the offline parser: object nouns, object parts, colours, boundaries.

The lists were grown from the 256 real CityNav descriptions (val_unseen, birmingham_block_5) and the
synthetic worlds' templates; the tests that measure accuracy on them are the guard against drift.
Words that are neither here nor known adjectives can still be classed by MiniLM similarity
(:mod:`services.reasoner.semantic`), which is optional.
"""

from __future__ import annotations

from functools import lru_cache

from rapidfuzz.distance import OSA

from shared.schemas.vocab import ObjectClass

B, C, V, P, R, G, T, O = (  # noqa: E741 — one letter per class keeps the tables readable
    ObjectClass.BUILDING,
    ObjectClass.CAR,
    ObjectClass.VAN_TRUCK,
    ObjectClass.PARKING_LOT,
    ObjectClass.ROAD,
    ObjectClass.GROUND,
    ObjectClass.TREE_VEGETATION,
    ObjectClass.OTHER,
)

#: Singular noun → class. Plurals are derived by :func:`lemma`.
NOUNS: dict[str, ObjectClass] = {
    **dict.fromkeys(
        (
            "building",
            "bldg",
            "house",
            "home",
            "shed",
            "structure",
            "warehouse",
            "store",
            "shop",
            "office",
            "bungalow",
            "cottage",
            "duplex",
            "apartment",
            "residence",
            "dwelling",
            "mansion",
            "hut",
            "barn",
            "factory",
            "depot",
            "hotel",
            "restaurant",
            "pub",
            "church",
            "school",
            "hall",
            "tower",
            "garage",
            "supermarket",
            "storehouse",
            "annex",
            "annexe",
            "extension",
            "outbuilding",
            "terrace",
            "semi",
            "property",
            "premises",
            "homes",
        ),
        B,
    ),
    **dict.fromkeys(
        (
            "car",
            "vehicle",
            "automobile",
            "auto",
            "sedan",
            "saloon",
            "suv",
            "hatchback",
            "coupe",
            "taxi",
            "cab",
            "jeep",
            "convertible",
            "wagon",
            "motorcar",
            "motor",
        ),
        C,
    ),
    **dict.fromkeys(
        ("van", "truck", "lorry", "pickup", "minivan", "minibus", "bus", "trailer", "camper", "ambulance"), V
    ),
    **dict.fromkeys(("lot", "carpark", "parking"), P),
    **dict.fromkeys(
        ("road", "street", "avenue", "highway", "roundabout", "motorway", "lane", "boulevard", "cul", "alley"), R
    ),
    **dict.fromkeys(("grass", "lawn", "field", "ground", "park", "garden", "meadow", "pitch", "yard"), G),
    **dict.fromkeys(("tree", "bush", "hedge", "shrub", "vegetation", "woods", "forest", "foliage", "hedgerow"), T),
    **dict.fromkeys(
        ("container", "dumpster", "bin", "sign", "pool", "fountain", "lounger", "porch", "track", "footpath"), O
    ),
}

_NOUNS_BY_LETTER: dict[str, tuple[str, ...]] = {}
for _noun in NOUNS:
    _NOUNS_BY_LETTER[_noun[0]] = (*_NOUNS_BY_LETTER.get(_noun[0], ()), _noun)

#: Two-word objects, matched before single nouns.
COMPOUNDS: dict[tuple[str, str], ObjectClass] = {
    ("parking", "lot"): P,
    ("parking", "area"): P,
    ("parking", "space"): P,
    ("parking", "yard"): P,
    ("parking", "spot"): P,
    ("parking", "place"): P,
    ("car", "park"): P,
    ("parking", "garage"): P,
    ("traffic", "circle"): R,
    ("bus", "stop"): O,
    ("sports", "field"): G,
    ("solar", "panel"): O,
    ("solar", "panels"): O,
}

#: Parts of an object: a colour in front of them describes the part, not the object.
PARTS: dict[str, str] = {
    "roof": "roof",
    "roofs": "roof",
    "roofed": "roof",
    "rooftop": "roof",
    "rooftops": "roof",
    "wall": "wall",
    "walls": "wall",
    "walled": "wall",
    "door": "door",
    "doors": "door",
    "window": "window",
    "windows": "window",
    "front": "front",
    "trim": "trim",
    "lines": "lines",
    "line": "lines",
    "outline": "lines",
    "outlines": "lines",
    "chimney": "chimney",
    "panels": "panels",
    "panel": "panels",
    "panelled": "panels",
    "paneled": "panels",
    "leaves": "leaves",
    "sign": "sign",
    "signs": "sign",
    "side": "side",
    "sides": "side",
    "top": "top",
    "stripe": "stripe",
    "stripes": "stripe",
    "lined": "lines",
}

#: Parts whose colour is the object's own colour (the body seen from the air is walls and roof,
#: but a roof has its own attribute; walls are the object's colour).
BODY_PARTS = frozenset({"wall"})

DETERMINERS = frozenset(
    {"a", "an", "the", "this", "that", "these", "those", "its", "his", "her", "their", "our", "my", "your"}
)
NUMBER_WORDS: dict[str, int] = {
    "one": 1,
    "two": 2,
    "three": 3,
    "four": 4,
    "five": 5,
    "six": 6,
    "seven": 7,
    "eight": 8,
    "nine": 9,
    "ten": 10,
    "both": 2,
    "several": 3,
    "multiple": 3,
    "many": 3,
    "some": 2,
    "few": 2,
    "couple": 2,
}
ORDINALS: dict[str, int] = {
    "first": 1,
    "second": 2,
    "third": 3,
    "fourth": 4,
    "fifth": 5,
    "sixth": 6,
    "seventh": 7,
    "eighth": 8,
    "ninth": 9,
    "tenth": 10,
    "1st": 1,
    "2nd": 2,
    "3rd": 3,
    "4th": 4,
    "5th": 5,
    "6th": 6,
    "7th": 7,
    "8th": 8,
    "9th": 9,
    "10th": 10,
}

#: Tokens that end a noun phrase when walking left from its head or right into its modifiers.
PREPOSITIONS = frozenset(
    {
        "of",
        "on",
        "in",
        "at",
        "to",
        "from",
        "with",
        "by",
        "near",
        "behind",
        "between",
        "across",
        "next",
        "beside",
        "besides",
        "off",
        "along",
        "above",
        "below",
        "under",
        "over",
        "into",
        "onto",
        "around",
        "against",
        "toward",
        "towards",
        "for",
        "opposite",
        "beyond",
        "inside",
        "outside",
        "within",
        "past",
        "after",
        "before",
        "facing",
        "adjacent",
        "close",
        "closed",
        "underneath",
        "beneath",
        "among",
        "amongst",
        "like",
    }
)
VERBS = frozenset(
    {
        "is",
        "are",
        "was",
        "were",
        "be",
        "been",
        "being",
        "has",
        "have",
        "had",
        "parked",
        "park",
        "located",
        "situated",
        "positioned",
        "covers",
        "cover",
        "appears",
        "appear",
        "seems",
        "sits",
        "sitting",
        "stands",
        "standing",
        "found",
        "marked",
        "connected",
        "attached",
        "surrounded",
        "covered",
        "cut",
        "lies",
        "faces",
        "facing",
        "connects",
        "connecting",
        "adjoining",
        "shares",
        "turn",
        "turning",
        "heading",
        "coming",
        "going",
        "viewed",
        "viewing",
        "looking",
        "drive",
        "driving",
        "take",
        "go",
        "can",
        "could",
        "may",
        "might",
        "will",
        "would",
        "should",
        "must",
        "do",
        "does",
        "did",
        "named",
        "called",
        "known",
        "consisting",
        "visiting",
        "bordering",
        "angled",
        "shown",
    }
)
RELATIVES = frozenset({"that", "which", "who", "where", "whose", "when", "if", "while", "as", "because", "but"})
PUNCT_BOUNDARIES = frozenset({".", "!", "?", ";", ":", "(", ")", "[", "]", "{", "}", '"', "'"})

#: Leading words of a description that introduce the target ("This is a ...", "It is the ...").
INTRO_PATTERNS: tuple[tuple[str, ...], ...] = (
    ("this", "is"),
    ("it", "is"),
    ("these", "are"),
    ("this", "covers"),
    ("this", "may", "be"),
    ("this", "appears", "to", "be"),
    ("this", "seems", "to", "be"),
    ("there", "is"),
    ("there", "are"),
    ("the", "target", "is"),
    ("target", "is"),
    ("find", "the"),
    ("find", "a"),
    ("find",),
    ("look", "for"),
    ("locate", "the"),
    ("locate",),
    ("search", "for"),
)

#: First words that mark a leading context phrase ("With Cliveden Avenue in the top right corner, it is ...").
CONTEXT_STARTERS = frozenset(
    PREPOSITIONS
    | {
        "if",
        "when",
        "north",
        "south",
        "east",
        "west",
        "northeast",
        "northwest",
        "southeast",
        "southwest",
        "left",
        "right",
        "heading",
        "going",
        "coming",
        "turning",
        "viewing",
        "looking",
        "as",
        "once",
        "while",
        "just",
        "directly",
        "straight",
    }
)


# --- roads and sides: one set for every reader (road sides, phrases, roles, relations, counts) ---

#: Common nouns of a road: "the road named X", "the other side of the street", "of the road".
ROAD_NOUNS = frozenset({"road", "street", "lane", "avenue", "drive", "way", "carriageway", "highway", "roadway"})
#: Road nouns and the endings of road names a mention may leave out ("along Marsh (Grove)"), read
#: after a road's name and standing for it ("on the right side of the close").
ROAD_NAME_ENDINGS = ROAD_NOUNS | {"rd", "st", "grove", "close"}

#: The compass sides, clockwise from north.
COMPASS = ("north", "east", "south", "west")
#: Side words → the side as said: a hand, the picture's top or bottom, or a compass side ("from the
#: left", "the upper row", "the southern end").
SIDES: dict[str, str] = {
    **{c: c for c in COMPASS},
    **{c + "ern": c for c in COMPASS},
    "left": "left",
    "right": "right",
    "top": "top",
    "bottom": "bottom",
    "upper": "top",
    "lower": "bottom",
}
#: "the northernmost row", "the leftmost car": the furthest towards a side.
MOST_SIDES: dict[str, str] = {
    **{c + "ernmost": c for c in COMPASS},
    "topmost": "top",
    "bottommost": "bottom",
    "leftmost": "left",
    "rightmost": "right",
}
#: Picture sides on the map: the annotators looked at a north-up view, so "left" is west.
NORTH_UP: dict[str, str] = {"top": "north", "bottom": "south", "left": "west", "right": "east"}
#: Side words → compass side, picture words read north-up ("the left side of the road": its west).
COMPASS_SIDES: dict[str, str] = {w: NORTH_UP.get(s, s) for w, s in SIDES.items()}
OPPOSITE: dict[str, str] = {
    "north": "south",
    "south": "north",
    "east": "west",
    "west": "east",
    "left": "right",
    "right": "left",
    "top": "bottom",
    "bottom": "top",
}


def lemma(word: str) -> str:
    """Singular of a noun as the lexicon spells it ("houses" → "house", "lorries" → "lorry")."""
    if word in NOUNS or word in PARTS:
        return word
    for suffix, repl in (("ies", "y"), ("ches", "ch"), ("shes", "sh"), ("xes", "x"), ("sses", "ss"), ("s", "")):
        if word.endswith(suffix) and len(word) > len(suffix) + 1:
            base = word[: -len(suffix)] + repl
            if base in NOUNS:
                return base
    return word


@lru_cache(maxsize=8192)
def misspelt_noun(word: str) -> str | None:
    """The lexicon noun a typo stands for ("hatchbacck" → "hatchback", "buliding" → "building").

    One edit (a transposition counts as one) in a word of six letters or more, same first letter;
    inflections of other words ("stored") stay out because one edit is at most 15 % of the word.
    """
    if len(word) == 4 and word.isalpha():  # a dropped letter of a five-letter noun: "hose" → "house"
        found = {n for n in _NOUNS_BY_LETTER.get(word[0], ()) if len(n) == 5 and OSA.distance(word, n) == 1}
        return found.pop() if len(found) == 1 else None
    if len(word) < 5 or not word.isalpha():
        return None
    for i in range(1, len(word)):  # a doubled letter: "housse" → "house"
        if word[i] == word[i - 1] and word[:i] + word[i + 1 :] in NOUNS and word not in NOUNS:
            return word[:i] + word[i + 1 :]
    best: tuple[float, str] | None = None
    for noun in _NOUNS_BY_LETTER.get(word[0], ()):
        if abs(len(noun) - len(word)) > 1:
            continue
        if len(word) == 5 and (len(noun) != 5 or sorted(noun) != sorted(word)):
            continue  # five letters: only a swap of two letters ("hosue")
        s = OSA.normalized_similarity(word, noun)
        if (s >= 0.85 or (len(word) == 5 and s >= 0.8)) and (best is None or s > best[0]):
            best = (s, noun)
    return best[1] if best else None


def is_plural_noun(word: str) -> bool:
    return word != lemma(word) and word.endswith("s")
