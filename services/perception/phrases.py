"""Open-vocabulary phrases → the closed :class:`ObjectClass` vocabulary.

Grounding DINO answers with token spans of the caption ("dark red car", "lot"), the orchestrator
sends instruction labels ("white van", "the parking lot"); memory and the evaluation need one of the
eight classes. The head noun decides: the phrase is cut at its first preposition ("car *in* the
parking lot" is a car) and the last class keyword before the cut wins; multi-word keywords ("car
park", "parking lot") are matched before single words. Typos are tolerated by a fuzzy match of
each word against the keyword list.
"""

from __future__ import annotations

import re
from functools import lru_cache

from rapidfuzz import fuzz, process

from shared.schemas.vocab import Color, ObjectClass

_KEYWORDS: dict[str, ObjectClass] = {
    # vehicles
    "car": ObjectClass.CAR,
    "cars": ObjectClass.CAR,
    "sedan": ObjectClass.CAR,
    "hatchback": ObjectClass.CAR,
    "suv": ObjectClass.CAR,
    "vehicle": ObjectClass.CAR,
    "vehicles": ObjectClass.CAR,
    "automobile": ObjectClass.CAR,
    "taxi": ObjectClass.CAR,
    "van": ObjectClass.VAN_TRUCK,
    "vans": ObjectClass.VAN_TRUCK,
    "truck": ObjectClass.VAN_TRUCK,
    "trucks": ObjectClass.VAN_TRUCK,
    "lorry": ObjectClass.VAN_TRUCK,
    "bus": ObjectClass.VAN_TRUCK,
    "pickup": ObjectClass.VAN_TRUCK,
    "trailer": ObjectClass.VAN_TRUCK,
    "minibus": ObjectClass.VAN_TRUCK,
    "van_truck": ObjectClass.VAN_TRUCK,
    # structures
    "building": ObjectClass.BUILDING,
    "buildings": ObjectClass.BUILDING,
    "house": ObjectClass.BUILDING,
    "houses": ObjectClass.BUILDING,
    "roof": ObjectClass.BUILDING,
    "rooftop": ObjectClass.BUILDING,
    "tower": ObjectClass.BUILDING,
    "hall": ObjectClass.BUILDING,
    "church": ObjectClass.BUILDING,
    "school": ObjectClass.BUILDING,
    "store": ObjectClass.BUILDING,
    "shop": ObjectClass.BUILDING,
    "warehouse": ObjectClass.BUILDING,
    "office": ObjectClass.BUILDING,
    "garage": ObjectClass.BUILDING,
    "apartment": ObjectClass.BUILDING,
    "college": ObjectClass.BUILDING,
    "hotel": ObjectClass.BUILDING,
    "hospital": ObjectClass.BUILDING,
    "station": ObjectClass.BUILDING,
    # paved areas
    "parking lot": ObjectClass.PARKING_LOT,
    "parking area": ObjectClass.PARKING_LOT,
    "parking": ObjectClass.PARKING_LOT,
    "car park": ObjectClass.PARKING_LOT,
    "carpark": ObjectClass.PARKING_LOT,
    "parking_lot": ObjectClass.PARKING_LOT,
    "lot": ObjectClass.PARKING_LOT,
    "road": ObjectClass.ROAD,
    "roads": ObjectClass.ROAD,
    "street": ObjectClass.ROAD,
    "lane": ObjectClass.ROAD,
    "avenue": ObjectClass.ROAD,
    "highway": ObjectClass.ROAD,
    "intersection": ObjectClass.ROAD,
    "crossroad": ObjectClass.ROAD,
    "roundabout": ObjectClass.ROAD,
    "driveway": ObjectClass.ROAD,
    # open ground and vegetation
    "ground": ObjectClass.GROUND,
    "grass": ObjectClass.GROUND,
    "lawn": ObjectClass.GROUND,
    "field": ObjectClass.GROUND,
    "park": ObjectClass.GROUND,
    "meadow": ObjectClass.GROUND,
    "green space": ObjectClass.GROUND,
    "green area": ObjectClass.GROUND,
    "green_space": ObjectClass.GROUND,
    "garden": ObjectClass.GROUND,
    "pitch": ObjectClass.GROUND,
    "square": ObjectClass.GROUND,
    "plaza": ObjectClass.GROUND,
    "tree": ObjectClass.TREE_VEGETATION,
    "trees": ObjectClass.TREE_VEGETATION,
    "bush": ObjectClass.TREE_VEGETATION,
    "bushes": ObjectClass.TREE_VEGETATION,
    "hedge": ObjectClass.TREE_VEGETATION,
    "vegetation": ObjectClass.TREE_VEGETATION,
    "forest": ObjectClass.TREE_VEGETATION,
    "woods": ObjectClass.TREE_VEGETATION,
    "shrub": ObjectClass.TREE_VEGETATION,
    "tree_vegetation": ObjectClass.TREE_VEGETATION,
}

_COLOR_WORDS: dict[str, Color] = {
    "dark red": Color.DARK_RED,
    "maroon": Color.DARK_RED,
    "burgundy": Color.DARK_RED,
    "light blue": Color.LIGHT_BLUE,
    "sky blue": Color.LIGHT_BLUE,
    "dark blue": Color.DARK_BLUE,
    "navy": Color.DARK_BLUE,
    "grey": Color.GRAY,
    **{c.value.replace("_", " "): c for c in Color},
}

_PREPOSITIONS = frozenset(
    [
        "in",
        "on",
        "at",
        "near",
        "next",
        "by",
        "beside",
        "behind",
        "between",
        "of",
        "with",
        "along",
        "across",
        "under",
        "over",
        "from",
        "to",
        "inside",
        "outside",
        "around",
        "opposite",
    ]
)
_WORD = re.compile(r"[a-z_]+")
_SINGLE = sorted(k for k in _KEYWORDS if " " not in k)
_MULTI = sorted((k for k in _KEYWORDS if " " in k), key=len, reverse=True)
_FUZZY_MIN = 86.0  # rapidfuzz ratio; "buiding" → building, "car" never → "cars" confusion matters not


def _words(phrase: str) -> list[str]:
    return _WORD.findall(phrase.lower())


def _head_segment(words: list[str]) -> list[str]:
    for i, w in enumerate(words):
        if w in _PREPOSITIONS and i > 0:
            return words[:i]
    return words


def _word_class(word: str) -> ObjectClass | None:
    cls = _KEYWORDS.get(word)
    if cls is not None or len(word) < 4:
        return cls
    match = process.extractOne(word, _SINGLE, scorer=fuzz.ratio, score_cutoff=_FUZZY_MIN)
    return _KEYWORDS[match[0]] if match else None


def _segment_class(words: list[str]) -> ObjectClass | None:
    text = " ".join(words)
    best: tuple[int, ObjectClass] | None = None
    for key in _MULTI:  # the position of a multi-word keyword is where it ends
        for m in re.finditer(rf"\b{re.escape(key)}\b", text):
            end = text[: m.end()].count(" ")
            if best is None or end > best[0]:
                best = (end, _KEYWORDS[key])
    for i, w in enumerate(words):
        cls = _word_class(w)
        if cls is not None and (best is None or i > best[0]):
            best = (i, cls)
    return best[1] if best else None


@lru_cache(maxsize=4096)
def phrase_class(phrase: str) -> ObjectClass:
    """The object class a phrase names (``OTHER`` when it names none)."""
    words = _words(phrase)
    if not words:
        return ObjectClass.OTHER
    return _segment_class(_head_segment(words)) or _segment_class(words) or ObjectClass.OTHER


@lru_cache(maxsize=4096)
def phrase_color(phrase: str) -> Color | None:
    """A colour the phrase names, two-word names first ("dark red" before "red")."""
    text = " ".join(_words(phrase))
    for name in sorted(_COLOR_WORDS, key=len, reverse=True):
        if re.search(rf"\b{re.escape(name)}\b", text):
            return _COLOR_WORDS[name]
    return None


def labels_by_class(labels: list[str] | tuple[str, ...]) -> dict[ObjectClass, str]:
    """First label naming each class (the phrase a detection of that class reports)."""
    out: dict[ObjectClass, str] = {}
    for label in labels:
        out.setdefault(phrase_class(label), label)
    return out


#: The captions used for a frame whose episode has no label config: every detectable class.
DEFAULT_LABELS: tuple[str, ...] = (
    "car",
    "van",
    "building",
    "parking lot",
    "road",
    "grass",
    "tree",
)
