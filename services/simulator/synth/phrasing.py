"""Phrase banks and sentence assembly for the voices that do not use the plain templates.

A description's relation constraints become *units* (one clause each: "in the car park of X",
"the third from the left"); each voice has its own bank of words for every unit and its own way of
joining them (a polite sentence, directions in the second person, or a run-on). Slots are the
describer's (``{R}``, ``{Lref}``, ``{dir}``, ``{k}`` …) plus ``{noun}`` and, for egocentric units,
``{hand}``, ``{heading}``, ``{via}`` (:class:`~services.simulator.synth.frames.Travel`).
The units say exactly the constraints, so the checker's proof holds for every voice.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from services.simulator.synth.checker import Kind
from services.simulator.synth.voices import Noise

K = Kind
Bank = Mapping[str, tuple[str, ...]]
Pick = Callable[[Sequence[str]], str]

#: Units in the order a person tends to say them: where, then which one, then what is beside it.
ORDER = (
    "in_lot",
    "row",
    "ordinal",
    "between",
    "on_road_parked",
    "on_road_moving",
    "driveway",
    "driveway_side",
    "driveway_side_ego",
    "fronts",
    "fronts_side",
    "fronts_side_ego",
    "fronts_corner",
    "nth",
    "nth_ego",
    "nth_side",
    "nth_side_ego",
    "corner",
    "side_of",
    "in_front_of",
    "next_to",
    "across_from",
    "behind",
    "has_car",
    "near",
)


def units_of(kinds: frozenset[Kind], moving: bool, ego: bool) -> list[str]:
    """The units that say ``kinds`` (``ego``: a travel frame is known for the road-side units)."""
    e = "_ego" if ego else ""
    out: list[str] = []
    corner_said = False
    if K.IN_DRIVEWAY in kinds:
        out.append(f"driveway_side{e}" if K.ROAD_SIDE in kinds else "driveway")
    elif K.NTH_FROM_CORNER in kinds:
        out.append(f"nth_side{e}" if K.ROAD_SIDE in kinds else f"nth{e}")
    elif K.FRONTS in kinds and K.ROAD_SIDE in kinds:
        out.append(f"fronts_side{e}")
    elif K.FRONTS in kinds and K.CORNER in kinds:
        out.append("fronts_corner")
        corner_said = True
    elif K.FRONTS in kinds:
        out.append("fronts")
    if K.ON_ROAD in kinds:
        out.append("on_road_moving" if moving else "on_road_parked")
    simple = {
        K.IN_LOT: "in_lot",
        K.ROW: "row",
        K.ORDINAL: "ordinal",
        K.BETWEEN: "between",
        K.SIDE_OF: "side_of",
        K.IN_FRONT_OF: "in_front_of",
        K.NEXT_TO: "next_to",
        K.ACROSS_FROM: "across_from",
        K.BEHIND: "behind",
        K.HAS_CAR: "has_car",
        K.NEAR_VEHICLE: "near",
    }
    if not corner_said:
        simple[K.CORNER] = "corner"
    out += [u for k, u in simple.items() if k in kinds]
    return sorted(out, key=ORDER.index)


# --- local: a polite British resident --------------------------------------------------------

LOCAL: Bank = {
    "in_lot": ("in the {lot} at {L}", "in {L}'s {lot}", "parked up in the {lot} by {L}"),
    "row": ("in the {row}", "along the {row}"),
    "ordinal": ("{ordw} {end}", "the {ordw} one {end}"),
    "between": ("sat between {between}", "in between {between}", "flanked by {between}"),
    "on_road_parked": ("parked by the pavement on {R}", "parked up on {R}", "pulled up at the kerb on {R}"),
    "on_road_moving": ("driving along {R}", "making its way down {R}", "heading along {R}"),
    "driveway": ("on a drive on {R}", "parked on the drive of a house on {R}"),
    "driveway_side": ("on a drive on the {dir} side of {R}", "parked on a drive, {dir} side of {R}"),
    "fronts": ("on {R}", "along {R}", "that fronts onto {R}"),
    "fronts_side": ("on the {dir} side of {R}", "on {R}, the {dir} side of the road"),
    "fronts_corner": ("on {R}, right on the corner with {R2}", "on the corner where {R} meets {R2}, facing {R}"),
    "nth": ("on {R}, {k} in from the corner with {R2}", "{k} along {R} from the {R2} end"),
    "nth_side": (
        "on the {dir} side of {R}, {k} in from {R2}",
        "{k} from the {R2} end of {R}, on the {dir} side",
    ),
    "corner": ("on the corner of {R} and {R2}", "where {R} meets {R2}", "just by the {R}/{R2} junction"),
    "side_of": ("just {dir} of {Lref}", "on the {dir} side of {Lref}"),
    "in_front_of": ("just outside {Lref}", "outside the front of {Lref}"),
    "next_to": ("next door to {Lref}", "right alongside {Lref}"),
    "across_from": ("opposite {Lref}", "over the road from {Lref}"),
    "behind": ("at the back of {Lref}", "round the back of {Lref}"),
    "has_car": ("with {hascar} on the drive", "that has {hascar} parked on its drive"),
    "near": ("next to {near}", "beside {near}"),
}
LOCAL_FRAMES = (
    "Could you find {body}, please?",
    "Please look for {body}.",
    "I'm after {body}, thank you.",
    "It's {body}.",
    "We need {body}, please.",
)

# --- guide: directions in the second person --------------------------------------------------

GUIDE: Bank = {
    "in_lot": ("in the {lot} at {L}", "once you're in {L}'s {lot}"),
    "row": ("go to the {row}", "in the {row}"),
    "ordinal": ("counting {end}, the {ordw}", "it's {ordw} {end}"),
    "between": ("sandwiched between {between}", "between {between}"),
    "on_road_parked": ("as you go along {R}, parked at the side", "on {R}, parked up"),
    "on_road_moving": ("moving along {R}", "on {R}, driving"),
    "driveway": ("in a driveway as you go down {R}", "pulled into a driveway off {R}"),
    "driveway_side": ("in a driveway on the {dir} side as you go down {R}",),
    "driveway_side_ego": (
        "in a driveway on your {hand} as you come down {R}{from}",
        "with {R} ahead of you{from}, in a driveway on the {hand}-hand side",
    ),
    "fronts": ("as you go along {R}", "facing {R}"),
    "fronts_side": ("on the {dir} side as you go down {R}", "facing {R} from its {dir} side"),
    "fronts_side_ego": (
        "on the {hand}-hand side when you come down {R}{from}",
        "keeping it on your {hand} as you come along {R}{from}",
    ),
    "fronts_corner": ("facing {R}, right at the corner with {R2}",),
    "nth": ("the {k} along {R} counting from {R2}",),
    "nth_ego": ("the {k} one along as you turn into {R} from {via}{heading}",),
    "nth_side": ("the {k} from {R2} on the {dir} side of {R}",),
    "nth_side_ego": (
        "the {k} {noun} on your {hand} as you turn into {R} from {via}{heading}",
        "turn into {R} from {via}{heading} and it's the {k} {noun} on your {hand}",
        "keep {via} behind you going into {R}{heading}: it's the {k} on your {hand}",
    ),
    "corner": ("right where {R} meets {R2}", "near the junction of {R} and {R2}"),
    "side_of": ("which you reach heading {dir} from {Lref}", "just {dir} of {Lref}"),
    "in_front_of": ("in front of {Lref} as you face it", "just outside {Lref}"),
    "next_to": ("right next to {Lref}", "beside {Lref}"),
    "across_from": ("on the other side of the road to {Lref}", "facing {Lref} across the street"),
    "behind": ("behind {Lref}, round the back", "at the rear of {Lref}"),
    "has_car": ("with {hascar} in the driveway", "the one with {hascar} out front"),
    "near": ("next to {near}", "right by {near}"),
}
GUIDE_LEADS = ("Look for", "You want", "Find", "Head for")

# --- rambler: one run-on, lower case, hedged --------------------------------------------------

RAMBLER: Bank = {
    "in_lot": ("in the {lot} of {L}", "in the {L} {lot}", "parked in that {lot} by {L}"),
    "row": ("in the {row}", "in the {row} of it"),
    "ordinal": ("{ordw} {end}", "like the {ordw} one {end}"),
    "between": ("between {between}", "with {between} either side of it", "stuck between {between}"),
    "on_road_parked": ("parked on {R}", "on the side of {R}", "parked along {R}"),
    "on_road_moving": ("driving on {R}", "going along {R}", "on {R} moving"),
    "driveway": ("in a driveway on {R}", "parked in someones driveway on {R}"),
    "driveway_side": ("in a driveway on the {dir} side of {R}", "in a driveway {dir} side of {R}"),
    "fronts": ("on {R}", "along {R}", "off {R}"),
    "fronts_side": ("on the {dir} side of {R}", "{dir} side of {R}"),
    "fronts_corner": ("on {R} on the corner with {R2}", "at the corner of {R} and {R2} facing {R}"),
    "nth": ("the {k} from the corner of {R} and {R2}", "{k} one in from {R2} on {R}"),
    "nth_side": ("on the {dir} side of {R} {k} from {R2}", "the {k} house from {R2} on the {dir} side of {R}"),
    "corner": ("near the corner of {R} and {R2}", "by where {R} and {R2} cross"),
    "side_of": ("{dir} of {Lref}", "on the {dir} side of {Lref}"),
    "in_front_of": ("in front of {Lref}", "right outside {Lref}"),
    "next_to": ("next to {Lref}", "right beside {Lref}", "by {Lref}"),
    "across_from": ("across from {Lref}", "across the road from {Lref}", "opposite {Lref}"),
    "behind": ("behind {Lref}", "at the back of {Lref}"),
    "has_car": ("with {hascar} in the driveway", "with {hascar} parked in front"),
    "near": ("next to {near}", "near {near}"),
}
RAMBLER_HEADS = (
    "its a {head}",
    "there is a {head}",
    "ok so the {head}",
    "the {head}",
    "i think its a {head}",
    "so its kind of a {head}",
)
RAMBLER_JOINS = (" and ", ", ", " and its ", ", and its ", " and i think its ", ", kind of ", " and its like ")
#: Real texts end without a full stop 17.2 % of the time (44 of 256; measured as in voices.py).
RAMBLER_NO_STOP = 0.17

BANKS: dict[str, Bank] = {"local": LOCAL, "guide": GUIDE, "rambler": RAMBLER}

#: Words for the target by voice (the plain writer's are in templates.py).
LEXICON: dict[str, dict[str, tuple[str, ...]]] = {
    "local": {
        "detached": ("detached house", "house"),
        "semi": ("semi", "semi-detached house", "semi-detached"),
        "end": ("end terrace", "end-of-terrace house"),
        "terrace": ("terraced house", "mid-terrace", "terrace house"),
        "commercial": ("building", "premises", "block"),
        "warehouse": ("industrial unit", "unit", "warehouse"),
        "lot": ("car park",),
        "car": ("car", "motor", "car"),
        "van": ("van",),
        "truck": ("lorry",),
    },
    "guide": {
        "house": ("house", "home"),
        "commercial": ("building",),
        "warehouse": ("warehouse", "big shed"),
        "lot": ("parking lot", "lot"),
        "car": ("car",),
        "van": ("van",),
        "truck": ("truck",),
    },
    "rambler": {
        "house": ("house", "house", "home", "place"),
        "commercial": ("building", "building thing"),
        "warehouse": ("warehouse", "big building"),
        "lot": ("parking lot", "car park", "parking area"),
        "car": ("car", "car"),
        "van": ("van",),
        "truck": ("truck", "lorry"),
    },
}


def clauses(voice: str, units: Sequence[str], slots: Mapping[str, str], pick: Pick) -> list[str]:
    bank = BANKS[voice]
    return [pick(bank[u]).format_map(slots) for u in units]


def head(voice: str, group: str, s: Mapping[str, str], pick: Pick) -> str:
    """The target itself: "the grey semi", "the house with the gray roof"."""
    if group == "lot":
        return f"the {s['noun']}"
    if group == "vehicle":
        return f"the {s['col']} {s['noun']}"
    if voice == "local":
        estate = " on the industrial estate" if s["noun"] in LEXICON["local"]["warehouse"] else ""
        return pick((f"the {s['col']}-roofed {s['noun']}", f"the {s['noun']} with the {s['col']} roof")) + estate
    return pick((f"the {s['noun']} with a {s['col']} roof", f"the {s['col']} roof {s['noun']}"))


def _join(parts: Sequence[str]) -> str:
    if len(parts) <= 2:
        return ", ".join(parts)
    return ", ".join(parts[:-1]) + " and " + parts[-1]


def assemble(voice: str, group: str, cl: Sequence[str], s: Mapping[str, str], pick: Pick) -> str:
    """One description in the voice's shape from the target's head and its clauses."""
    h = head(voice, group, s, pick)
    if voice == "local":
        body = h + (" " + cl[0] if cl else "") + ("".join(", " + c for c in cl[1:2]))
        body += "".join(" and " + c for c in cl[2:])
        return pick(LOCAL_FRAMES).format(body=body)
    if voice == "guide":
        lead = pick(GUIDE_LEADS)
        if cl and cl[0].startswith(("turn into", "keep ", "with ")):
            tail = f" ({_join(cl[1:])})" if cl[1:] else ""
            return f"{cl[0][0].upper()}{cl[0][1:]}{tail}. {lead} {h}."
        body = f"{lead} {h}"
        for i, c in enumerate(cl):
            body += (", " if i or c.startswith(("the ", "it's ", "counting ")) else " ") + c
        return body + "."
    # rambler
    out = pick(RAMBLER_HEADS).format(head=h.removeprefix("the "))
    for i, c in enumerate(cl):
        out += (" " if i == 0 else pick((" ", ", ") if c.startswith("with ") else RAMBLER_JOINS)) + c
    return out


#: Asides that are true but do not identify ("near the edge of the map"), by voice.
FLAVOUR: dict[str, dict[str, tuple[str, ...]]] = {
    "plain": {
        "edge": ("It is near the edge of the map.", "It is close to the edge of the map."),
        "tree": ("There is a tree next to it.", "A tree stands right beside it."),
        "full": ("There are lots of cars parked in it.",),
    },
    "local": {
        "edge": ("It's right at the edge of the map.", "You'll find it near the edge of the map."),
        "tree": ("There's a tree just beside it.", "It has a tree right next to it."),
        "full": ("It's usually full of cars.", "There are plenty of cars parked in it."),
    },
    "guide": {
        "edge": ("You'll be near the edge of the map.", "If you reach the map's edge, you've gone just far enough."),
        "tree": ("There's a tree right next to it.",),
        "full": ("It's packed with cars.",),
    },
    "rambler": {
        "edge": ("its near the edge of the map", "its kind of at the edge of the map"),
        "tree": ("theres a tree next to it", "a tree right by it i think"),
        "full": ("theres loads of cars in it", "lots of cars parked there"),
    },
}


def typo_word(word: str, rng: np.random.Generator, keep_first: bool) -> str:
    """Swap two neighbours, drop one letter or double one (never the first letter)."""
    letters = [i for i, ch in enumerate(word) if ch.isalpha() and (i > 0 or not keep_first)]
    if len(letters) < 3:
        return word
    i = letters[int(rng.integers(1, len(letters) - 1))]
    op = int(rng.integers(3))
    if op == 0 and i + 1 < len(word) and word[i + 1].isalpha() and word[i + 1] != word[i]:
        return word[:i] + word[i + 1] + word[i] + word[i + 2 :]
    if op == 1:
        return word[:i] + word[i + 1 :]
    return word[:i] + word[i] + word[i:]


_DOUBLED = ("the", "a", "in", "on", "of", "to")


def slip(text: str, protected: set[str], noise: Noise, rng: np.random.Generator) -> str:
    """Per-word slips at ``noise``'s rates: typos (never in names or colours), one doubled short
    word, lost spaces. Draws only from ``rng`` so a quiet copy of the voice says the same words."""
    words = text.split(" ")
    for i, w in enumerate(words):
        core = w.strip(",.:;?!")
        eligible = core.isalpha() and len(core) >= 3 and core.lower() not in protected
        if rng.random() < noise.typo and eligible:
            words[i] = w.replace(core, typo_word(core, rng, keep_first=True), 1)
    if rng.random() < noise.doubled:
        short = [i for i, w in enumerate(words) if w in _DOUBLED]
        if short:
            i = short[int(rng.integers(len(short)))]
            words.insert(i, words[i])
    out = words[0]
    for w in words[1:]:
        out += ("" if rng.random() < noise.missing_space else " ") + w
    return out
