"""The plain writer's sentence templates, one per set of relation kinds and target group.

Each template's patterns say exactly the constraints of its kinds (the plain voice picks one); the
other voices compose clauses instead (:mod:`~services.simulator.synth.phrasing`). Word lists the
plain writer draws from live here too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from services.simulator.synth.checker import Kind
from services.simulator.synth.palette import color_words
from shared.schemas.vocab import Color

K = Kind


@dataclass(frozen=True)
class Template:
    """Sentence patterns for one set of relation kinds and one target group."""

    group: str  # vehicle | building | lot
    kinds: frozenset[Kind]
    patterns: tuple[str, ...]


def _t(group: str, kinds: Sequence[Kind], *patterns: str) -> Template:
    return Template(group, frozenset(kinds), patterns)


TEMPLATES: tuple[Template, ...] = (
    # --- vehicles ------------------------------------------------------------------------
    _t("vehicle", [K.IN_LOT], "The {col} {veh} parked in the {lot} of {L}.", "{Col} {veh} in the {L} {lot}."),
    _t(
        "vehicle",
        [K.IN_LOT, K.ROW],
        "The {col} {veh} in the {row} of the {lot} at {L}.",
        "A {col} {veh} parked in the {row} of {L}'s {lot}.",
    ),
    _t(
        "vehicle",
        [K.IN_LOT, K.BETWEEN],
        "The {col} {veh} in the {L} {lot}, between {between}.",
        "{Col} {veh} parked between {between} in the {lot} of {L}.",
    ),
    _t(
        "vehicle",
        [K.IN_LOT, K.ROW, K.ORDINAL],
        "The {col} {veh} in the {row} of the {L} {lot}, {ord}.",
        "In the {lot} of {L}, it is the {ordw} {veh} {end} in the {row}. The {veh} is {col}.",
    ),
    _t(
        "vehicle",
        [K.IN_LOT, K.ROW, K.BETWEEN],
        "The {col} {veh} in the {row} of the {lot} by {L}, parked between {between}.",
        "There is a {col} {veh} in the {row} of {L}'s {lot}. It sits between {between}.",
    ),
    _t("vehicle", [K.IN_LOT, K.NEAR_VEHICLE], "The {col} {veh} next to {near} in the {lot} of {L}."),
    _t("vehicle", [K.ON_ROAD], "The {col} {veh} {onroad} {R}.", "{Col} {veh} {onroad} {R}."),
    _t(
        "vehicle",
        [K.ON_ROAD, K.BETWEEN],
        "The {col} {veh} {onroad} {R} between {between}.",
        "On {R}, a {col} {veh} parked between {between}.",
    ),
    _t(
        "vehicle",
        [K.ON_ROAD, K.CORNER],
        "The {col} {veh} on {R} near the corner of {R} and {R2}.",
        "A {col} {veh} {onroad} {R}, close to the junction with {R2}.",
    ),
    _t(
        "vehicle",
        [K.ON_ROAD, K.SIDE_OF],
        "The {col} {veh} on {R}, {dir} of {Lref}.",
        "A {col} {veh} {onroad} {R} on the {dir} side of {Lref}.",
    ),
    _t(
        "vehicle",
        [K.ON_ROAD, K.IN_FRONT_OF],
        "The {col} {veh} on {R} in front of {Lref}.",
        "{Col} {veh} {onroad} {R}, right in front of {Lref}.",
    ),
    _t("vehicle", [K.ON_ROAD, K.NEAR_VEHICLE], "The {col} {veh} on {R} next to {near}."),
    _t(
        "vehicle",
        [K.IN_DRIVEWAY, K.FRONTS],
        "The {col} {veh} parked in a driveway on {R}.",
        "A {col} {veh} in the driveway of a house on {R}.",
    ),
    _t("vehicle", [K.IN_DRIVEWAY, K.FRONTS, K.ROAD_SIDE], "The {col} {veh} in a driveway on the {dir} side of {R}."),
    _t(
        "vehicle",
        [K.IN_DRIVEWAY, K.FRONTS, K.NEAR_VEHICLE],
        "The {col} {veh} parked in a driveway on {R}, next to {near}.",
        "A {col} {veh} in front of a house on {R}, beside {near}.",
    ),
    _t(
        "vehicle",
        [K.IN_DRIVEWAY, K.FRONTS, K.CORNER],
        "The {col} {veh} parked in a driveway on {R} near the corner with {R2}.",
    ),
    # --- buildings -----------------------------------------------------------------------
    _t(
        "building",
        [K.FRONTS, K.ROAD_SIDE],
        "The {bld} with a {col} roof on the {dir} side of {R}.",
        "{Col}-roofed {bld} on {R}, {dir} side of the road.",
    ),
    _t(
        "building",
        [K.FRONTS, K.ROAD_SIDE, K.NTH_FROM_CORNER],
        "The {k} {bld} from the corner of {R} and {R2}, on the {dir} side of {R}. It has a {col} roof.",
        "On the {dir} side of {R}, the {k} {bld} from {R2}, with a {col} roof.",
    ),
    _t("building", [K.FRONTS, K.NTH_FROM_CORNER], "The {col}-roofed {bld} on {R}, {k} from the corner with {R2}."),
    _t(
        "building",
        [K.FRONTS, K.CORNER],
        "The {bld} with the {col} roof at the corner of {R} and {R2}.",
        "{Col} roof {bld} on {R} at the junction with {R2}.",
    ),
    _t(
        "building",
        [K.FRONTS, K.HAS_CAR],
        "The {bld} on {R} with a {col} roof and {hascar} in the driveway.",
        "A {col}-roofed {bld} on {R}. There is {hascar} parked in front of it.",
    ),
    _t(
        "building",
        [K.FRONTS, K.ROAD_SIDE, K.HAS_CAR],
        "The {bld} on the {dir} side of {R} that has a {col} roof and {hascar} in its driveway.",
    ),
    _t(
        "building",
        [K.NEXT_TO],
        "The {col}-roofed {bld} next to {Lref}.",
        "A {bld} with a {col} roof beside {Lref}.",
    ),
    _t(
        "building",
        [K.ACROSS_FROM],
        "The {bld} with a {col} roof across the street from {Lref}.",
        "{Col} roof {bld} across the road from {Lref}.",
    ),
    _t(
        "building",
        [K.SIDE_OF],
        "The {col}-roofed {bld} to the {dir} of {Lref}.",
        "A {bld} with a {col} roof on the {dir} side of {Lref}.",
    ),
    _t(
        "building",
        [K.BEHIND],
        "The {col}-roofed {bld} behind {Lref}.",
        "This {bld} has a {col} roof and is behind {Lref}.",
    ),
    _t("building", [K.IN_FRONT_OF], "The {bld} with a {col} roof in front of {Lref}."),
    _t("building", [K.NEXT_TO, K.FRONTS], "The {col}-roofed {bld} on {R}, next to {Lref}."),
    _t("building", [K.ACROSS_FROM, K.FRONTS], "The {bld} on {R} with a {col} roof, across from {Lref}."),
    # --- parking lots --------------------------------------------------------------------
    _t("lot", [K.NEXT_TO], "The {lot} next to {Lref}.", "The {lot} right beside {Lref}."),
    _t("lot", [K.BEHIND], "The {lot} behind {Lref}.", "{Lot} located at the back of {Lref}."),
    _t("lot", [K.SIDE_OF], "The {lot} on the {dir} side of {Lref}.", "A {lot} to the {dir} of {Lref}."),
    _t("lot", [K.IN_FRONT_OF], "The {lot} in front of {Lref}."),
    _t("lot", [K.ACROSS_FROM], "The {lot} across the street from {Lref}.", "{Lot} across the road from {Lref}."),
)

TEMPLATE_INDEX: dict[tuple[str, frozenset[Kind]], Template] = {(t.group, t.kinds): t for t in TEMPLATES}
N_PATTERNS = sum(len(t.patterns) for t in TEMPLATES)
USED_RELATIONS = sorted({k.value for t in TEMPLATES for k in t.kinds})

ORDINALS = ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth")
ORDINALS_NUM = ("1st", "2nd", "3rd", "4th", "5th", "6th", "7th", "8th")
CAR_NOUNS = ("car", "car", "hatchback", "car")
VAN_NOUNS = {"van": ("van",), "truck": ("truck", "lorry")}
HOUSE_NOUNS = ("house", "house", "home", "building")
BUILDING_NOUNS = ("building", "building", "structure")
WAREHOUSE_NOUNS = ("warehouse", "industrial building", "building")
LOT_NOUNS = ("parking lot", "car park", "parking area")
#: Words a typo never touches (colours carry the target's identity; a misspelt one is a different fact).
COLOR_WORDS = frozenset(w for c in Color for word in color_words(c) for w in word.replace("-", " ").split())
