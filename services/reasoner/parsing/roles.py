"""What each mentioned landmark is to the target: the road it is on, the corner it is near, what a count
starts from, the side it lies on ("the 6th house on Portland Lane from the corner with Calthorpe Place":
Portland Lane → on, Calthorpe Place → corner + from).

The relation tags of the parse (:mod:`.relations`) say *that* a text has a corner or an ordinal; the
chain needs to know *which* landmark each one belongs to, and a description often names two or three.
Each mention is read from the words just before it (and, for "…, north side of the road", just after
it); a landmark mentioned twice collects the roles of both mentions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from services.reasoner.opchain import LandmarkRole, Role
from services.reasoner.parsing.landmarks import Mention
from services.reasoner.parsing.lexicon import COMPASS, COMPASS_SIDES, NORTH_UP, OPPOSITE, ROAD_NOUNS
from services.reasoner.parsing.relations import side_before
from services.reasoner.parsing.road_sides import (
    anaphoric_sides,
    in_with_phrase,
    side_after_road,
    side_before_road,
)
from shared.schemas.vocab import Relation

#: Words that name a parking lot ("the Sparkhill Library car park", "the parking area of …").
LOT_WORDS = frozenset({"lot", "park", "parking", "carpark", "area"})
_DETS = frozenset({"the", "a", "an", "its", "this", "that"})
_LOCATIVE = ("on", "along", "down", "off")
#: Heads of a frontage: what a house faces is the road it fronts (or, for a place, what it is in front of).
_FRONTAGE = frozenset({"facing", "faces", "face", "fronting", "fronts", "overlooking", "overlooks"})
#: Phrases ending just before a mention (determiners skipped) → the role they give it; longest first.
_PHRASES: tuple[tuple[tuple[str, ...], Role], ...] = tuple(
    sorted(
        (
            (("corner", "with"), Role.CORNER),
            (("junction", "with"), Role.CORNER),
            (("intersection", "with"), Role.CORNER),
            (("corner", "of"), Role.CORNER),
            (("junction", "of"), Role.CORNER),
            (("intersection", "of"), Role.CORNER),
            (("next", "to"), Role.NEXT_TO),
            (("beside",), Role.NEXT_TO),
            (("besides",), Role.NEXT_TO),
            (("adjacent", "to"), Role.NEXT_TO),
            (("connected", "to"), Role.NEXT_TO),
            (("attached", "to"), Role.NEXT_TO),
            (("adjoining",), Role.NEXT_TO),
            (("across", "from"), Role.ACROSS),
            (("across", "to"), Role.ACROSS),
            (("across",), Role.ACROSS),
            (("across", "the", "street", "from"), Role.ACROSS),
            (("across", "the", "road", "from"), Role.ACROSS),
            (("opposite",), Role.ACROSS),
            (("opposite", "of"), Role.ACROSS),
            (("in", "front", "of"), Role.IN_FRONT),
            (("behind",), Role.BEHIND),
            (("back", "of"), Role.BEHIND),
            (("rear", "of"), Role.BEHIND),
            (("near",), Role.NEAR),
            (("close", "to"), Role.NEAR),
            (("between",), Role.BETWEEN),
            (("in", "between"), Role.BETWEEN),
            (("on",), Role.ON),
            (("along",), Role.ON),
            (("onto",), Role.ON),
            (("off",), Role.ON),
            (("down",), Role.ON),
            (("in",), Role.IN),
            (("inside",), Role.IN),
            (("within",), Role.IN),
        ),
        key=lambda c: -len(c[0]),
    )
)
#: Lot phrases just before a mention: "the car park of X", "the parking lot at X", "the lot by X".
_LOT_LINKS = frozenset({"of", "at", "by", "for", "serving"})
#: Two-word links of belonging: "the car park belonging to X", "the lot owned by X", "used by X".
_LOT_LINKS_2 = frozenset(
    {("belonging", "to"), ("owned", "by"), ("attached", "to"), ("used", "by"), ("run", "by"), ("reserved", "for")}
)
_SIDE_LINKS = frozenset({"of"})
#: Relation tags of the target to a landmark, from its roles (the parse's ``primary_relation``).
ROLE_RELATIONS: dict[Role, Relation] = {
    Role.ON: Relation.ON_ROAD,
    Role.IN: Relation.INSIDE,
    Role.NEXT_TO: Relation.NEXT_TO,
    Role.ACROSS: Relation.ACROSS_FROM,
    Role.IN_FRONT: Relation.IN_FRONT_OF,
    Role.BEHIND: Relation.BEHIND,
    Role.CORNER: Relation.CORNER,
    Role.NEAR: Relation.NEAR,
}


#: A noun phrase that names a road or a stretch of it, in front of the road's name: "along the road
#: named X", "on the edge of X", "in the curve of X" say of X what the preposition says of the phrase.
_NAMING = frozenset({"named", "called"})
#: Wider than :data:`.road_sides.ROAD_PARTS` on purpose: a cue before "the edge / middle / verge of X"
#: is a cue to X, while there "the left edge of X" must stay a side of X.
_ROAD_PARTS = frozenset({"edge", "curve", "bend", "stretch", "length", "part", "section", "middle", "verge", "lane"})


def _through_road_phrase(words: Sequence[str], j: int, floor: int) -> int:
    """Where the phrase the road's name heads starts (``j`` when none): "the road named" / "the edge of"."""
    if j - 2 >= floor and words[j - 1] in _NAMING and words[j - 2] in ROAD_NOUNS:
        return _skip_dets(words, j - 2, floor)
    if j - 2 >= floor and words[j - 1] == "of" and words[j - 2] in _ROAD_PARTS:
        return _skip_dets(words, j - 2, floor)
    return j


#: Parts of a place or a junction named in front of its name: the relation before the part is to
#: the place ("across the street from the short side of X", "across from the intersection of X").
_PLACE_PARTS = frozenset({"side", "end", "edge", "wing", "face", "facade", "frontage", "entrance", "intersection"})
_CORNER_PARTS = frozenset({"intersection"})
_PART_ADJECTIVES = frozenset({"short", "long", "narrow", "wide", "far", "near", "main", "other", "eastern", "western"})


def _through_part_phrase(words: Sequence[str], j: int, floor: int) -> int:
    """Where "(the) (short)? side of" in front of a name starts (``j`` when there is none)."""
    if not (j - 2 >= floor and words[j - 1] == "of" and words[j - 2] in _PLACE_PARTS):
        return j
    k = j - 2
    while k > floor and words[k - 1] in _PART_ADJECTIVES:
        k -= 1
    if k - 1 >= floor and words[k - 1] in (*COMPASS, *NORTH_UP):
        return j  # "the north side of X" is a side of X (see side_before), not a part before a cue
    return _skip_dets(words, k, floor)


def _through_naming(words: Sequence[str], j: int, floor: int) -> int:
    """Where "the <noun> named / called" in front of a name starts (``j`` when there is none)."""
    if j - 2 >= floor and words[j - 1] in _NAMING and words[j - 2].isalpha():
        return _skip_dets(words, j - 2, floor)
    return j


#: "X, which is at the back": a relative clause after a landmark that puts the target at its rear.
_REAR_CLAUSE = (
    ("that", "which"),
    ("is", "are", "sits", "stands", "lies"),
    ("in", "at", "to"),
    ("the",),
    ("back", "rear"),
)


def _rear_clause_after(words: Sequence[str], end: int, stop: int) -> bool:
    """ "… X that is in the back", "… X, which sits at the rear": the target is behind X."""
    k = end + 1 if end < stop and words[end] == "," else end
    tail = words[k : k + len(_REAR_CLAUSE)]
    return len(tail) == len(_REAR_CLAUSE) and all(w in alts for w, alts in zip(tail, _REAR_CLAUSE, strict=True))


_END_NOUNS = frozenset({"end", "termination", "terminus", "tip", "head"})
_END_LEADS = frozenset({"at", "near", "towards", "toward", "by", "to", "on", "is", "the", "of", ","})


def _end_before(words: Sequence[str], start: int, floor: int) -> bool:
    """ "at / near / towards the (very / dead / far) end of (the road) X"; not "from the end of X"
    (a count) nor "the north end of X" (a side)."""
    j = _skip_dets(words, start, floor)
    if not (j - 2 >= floor and words[j - 1] == "of" and words[j - 2] in _END_NOUNS):
        return False
    k = j - 2
    while k > floor and words[k - 1] in ("very", "dead", "far", "round", "circular", "closed"):
        k -= 1
    k = _skip_dets(words, k, floor)
    return k <= floor or words[k - 1] in _END_LEADS


def _skip_dets(words: Sequence[str], j: int, floor: int) -> int:
    while j > floor and words[j - 1] in _DETS:
        j -= 1
    return j


def _phrase_role(words: Sequence[str], j: int, floor: int) -> Role | None:
    for phrase, role in _PHRASES:
        n = len(phrase)
        if j - n >= floor and tuple(words[j - n : j]) == phrase:
            return role
    return None


def _lot_before(words: Sequence[str], j: int, floor: int) -> bool:
    """ "… the car park of X", "… the parking lot at X", "the lot belonging to X" (the lot is X's)."""
    if j - 2 >= floor and (words[j - 2], words[j - 1]) in _LOT_LINKS_2:
        j -= 1
    elif j - 1 < floor or words[j - 1] not in _LOT_LINKS:
        return False
    k = _skip_dets(words, j - 1, floor)
    return k - 1 >= floor and words[k - 1] in LOT_WORDS


def _lot_after(words: Sequence[str], end: int, stop: int) -> bool:
    """ "the X car park", "X's parking lot", "the X lot"."""
    after = [w for w in words[end : min(stop, end + 3)] if w not in ("-",)]
    return bool(after) and (
        after[0] in ("lot", "carpark")
        or after[:2] in (["car", "park"], ["parking", "lot"], ["parking", "area"], ["car", "parks"])
    )


def _side_after(words: Sequence[str], end: int, stop: int) -> str | None:
    """ "Queens Way, north side of the road" / "… on the north side of the street"."""
    k = end
    if k < stop and words[k] == ",":
        k += 1
    if k < stop and words[k] in ("on", "the"):
        k += 1
    if k < stop and words[k] == "the":
        k += 1
    tail = words[k : k + 5]
    if len(tail) >= 5 and tail[1] == "side" and tail[2] == "of" and tail[4] in ("road", "street", "lane"):
        return side_before(words, k + 1, k)
    return None


#: "…, across is X" / "behind is X": X is what is seen from the target, named after a copula; the
#: target's role towards it is the converse of the head ("behind is X": the target is in front of X).
_SEEN_HEADS: dict[str, Role] = {"across": Role.ACROSS, "opposite": Role.ACROSS, "behind": Role.IN_FRONT}
_COPULAS = frozenset({"is", "are", "lies", "stands", "sits"})


#: "X is in front of it", "X runs beside the building": the landmark is the subject and the target
#: the object, so the target's role is the converse (a road in front of or beside it is the road it
#: is on; a building in front of it is one the target is behind); a side turns round.
_SUBJECT_HEADS: tuple[tuple[tuple[str, ...], Role, Role], ...] = (  # phrase, role of a road, of a place
    (("in", "front", "of"), Role.ON, Role.BEHIND),
    (("behind",), Role.IN_FRONT, Role.IN_FRONT),
    (("next", "to"), Role.ON, Role.NEXT_TO),
    (("beside",), Role.ON, Role.NEXT_TO),
    (("alongside",), Role.ON, Role.NEXT_TO),
    (("adjacent", "to"), Role.ON, Role.NEXT_TO),
    (("across", "from"), Role.ACROSS, Role.ACROSS),
    (("opposite",), Role.ACROSS, Role.ACROSS),
)
_SUBJECT_VERBS = frozenset({"is", "are", "runs", "lies", "sits", "stands", "passes"})
_OPPOSITE_SIDE = {w: OPPOSITE[COMPASS_SIDES[w]] for w in (*COMPASS, "left", "right")}
_OBJECTS = frozenset({"it", "this", "the", "its", "that"})


def _subject_role(words: Sequence[str], end: int, stop: int, road: bool) -> tuple[Role | None, str | None]:
    """The target's role towards a landmark named as the subject of "X is <relation> it"."""
    k = end
    if k >= stop or words[k] not in _SUBJECT_VERBS:
        return None, None
    k += 1
    for phrase, of_road, of_place in _SUBJECT_HEADS:
        n = len(phrase)
        if tuple(words[k : k + n]) == phrase and k + n < stop and words[k + n] in _OBJECTS:
            return (of_road if road else of_place), None
    if words[k : k + 2] == ["to", "the"]:
        k += 2
    if k + 2 < stop and words[k] in _OPPOSITE_SIDE and words[k + 1] == "of" and words[k + 2] in _OBJECTS:
        return Role.SIDE, _OPPOSITE_SIDE[words[k]]
    return None, None


def _seen_after_copula(words: Sequence[str], j: int, floor: int) -> bool:
    return j - 2 >= floor and words[j - 1] in _COPULAS and words[j - 2] in _SEEN_HEADS


def mention_roles(
    words: Sequence[str], m: Mention, floor: int, stop: int, road: bool = False
) -> tuple[set[Role], str | None]:
    """The roles one mention gives its landmark, and the compass side of the target relative to it
    ("on the north side of" a road is also *on* it; of a building it is only a side)."""
    roles: set[Role] = set()
    j = _skip_dets(words, m.start, floor)
    side = side_before(words, m.start, floor)
    counted = _counted_from_side(words, m.start, floor)
    if side is not None and counted:
        side = None  # "the 2nd row from the top of X's car park": the count's side, not X's
    if side is None and road and not counted:
        side = side_before_road(words, m.start, floor)
        after = side_after_road(words, m.end, stop)
        if side is None and after is not None:
            side = OPPOSITE[after] if in_with_phrase(words, m.start, floor) else after
    if side is not None:
        roles.add(Role.SIDE)
        k = j
        while k > floor and words[k - 1] not in (*_LOCATIVE, "to", ",", "."):
            k -= 1
            if m.start - k > 6:
                break
        if road and k > floor and words[k - 1] in _LOCATIVE:
            roles.add(Role.ON)  # "on / along / down the south side of X": on X, on that side
    named = _through_naming(words, j, floor)
    if named != j and not road:
        j = named  # "behind the building named X": behind X
    role = _phrase_role(words, j, floor)
    part = _through_part_phrase(words, j, floor)
    if part != j:
        role = _phrase_role(words, part, floor) or role  # "across from the short side of X": across X
        if words[j - 2] in _CORNER_PARTS:
            roles.add(Role.CORNER)  # "across from the intersection of X": at X's corner too
    if j - 1 >= floor and words[j - 1] in _FRONTAGE:
        role = Role.ON if road else Role.IN_FRONT  # a house facing a road fronts it
    if road and (role is None or role is Role.IN):
        k = _through_road_phrase(words, j, floor)
        role = (_phrase_role(words, k, floor) or role) if k != j else role
        if role is Role.IN and k != j:
            role = Role.ON  # "in the curve of X": on X
    if role is not None and side is None:
        roles.add(role)
    if road and j - 1 >= floor and words[j - 1] == "into":
        roles.add(Role.ON)  # "as you turn into X": the road the count runs along
    if _lot_before(words, j, floor) or _lot_after(words, m.end, stop):
        roles.add(Role.IN)
    if j - 1 >= floor and words[j - 1] == "from":
        roles.add(Role.FROM)
    if _seen_after_copula(words, j, floor):
        roles |= {_SEEN_HEADS[words[j - 2]], Role.SEEN}
        roles.discard(Role.BEHIND)
    subject, turned = _subject_role(words, m.end, stop, road) if not roles else (None, None)
    if subject is not None:
        roles.add(subject)
        side = side or turned
    if road and _end_before(words, m.start, floor):
        roles |= {Role.END, Role.ON}  # "at the (very) end of X": on X, by its end
    if _rear_clause_after(words, m.end, stop):
        roles.add(Role.BEHIND)
    after = _side_after(words, m.end, stop)
    if after is not None:
        roles.add(Role.SIDE)
        side = side or after
    return roles, side


#: Words that end the span a "between … and" can run over: a clause ends, or a verb starts another.
_BETWEEN_BREAKS = frozenset({".", ";", "!", "?", "is", "are", "was", "which", "that", "who", "where", "with"})
#: How far back "between" may stand from the "and" before the landmark (the first conjunct's length).
_BETWEEN_REACH = 12


def second_of_between(words: Sequence[str], start: int, floor: int) -> bool:
    """The mention is the second conjunct of "between <first> and <mention>" whatever the first is
    (an object, a place with no name): an "and" just before its phrase (determiners and its own
    modifiers skipped, as far as the nearest "and"), and "between" before that "and" in the same
    clause. "between A and B" for two names is :func:`_conjoined`'s; "… between the cars, and X is
    beyond" ends the span at the verb."""
    j = start
    while j > floor and words[j - 1] != "and" and start - j < 4 and words[j - 1] not in _BETWEEN_BREAKS:
        j -= 1
    if j <= floor or words[j - 1] != "and":
        return False
    for k in range(j - 2, max(floor, j - 1 - _BETWEEN_REACH) - 1, -1):
        if words[k] == "between":
            return True
        if words[k] in _BETWEEN_BREAKS:
            return False
    return False


def landmark_roles(
    words: Sequence[str],
    mentions: Sequence[Mention],
    sentence_of: Mapping[int, tuple[int, int]],
    roads: Mapping[str, bool] | None = None,
) -> list[LandmarkRole]:
    """One role set per landmark (its mentions merged), in order of first mention.

    "corner of A and B": both are corner roads (B through the "and"). A landmark straight after
    "from" in a count ("the 5th house from Marsh Grove", "… from the corner with X") is what the
    count starts from.
    """
    out: dict[str, tuple[set[Role], str | None, int]] = {}
    prev: tuple[Mention, set[Role]] | None = None
    for m in mentions:
        a, b = sentence_of[m.start]
        roles, side = mention_roles(words, m, a, b, bool(roads and roads.get(m.name)))
        joined = prev is not None and _conjoined(words, prev[0].end, m.start)
        if joined and prev is not None and not roles & _OWN_CUES:
            roles |= prev[1] & _SHARED_BY_CONJUNCTS  # "across from A and B", "across is A and B"
        if joined and prev is not None and Role.CORNER in prev[1]:
            roles.add(Role.CORNER)
        if joined and prev is not None and Role.BETWEEN in prev[1]:
            roles.add(Role.BETWEEN)  # "between A and (the) B": both are the pair
        elif not roles & _OWN_CUES and second_of_between(words, m.start, a):
            roles.add(Role.BETWEEN)  # "between the dirt track and X": X and a thing are the pair
        if Role.CORNER in roles and _counted_from_corner(words, m.start, a):
            roles.add(Role.FROM)
        have = out.get(m.name)
        if have is None:
            out[m.name] = (roles, side, m.start)
        else:
            out[m.name] = (have[0] | roles, have[1] or side, have[2])
        prev = (m, roles)
    _resolve_road_anaphora(words, mentions, out, roads or {})
    return [LandmarkRole(name, frozenset(r), side, first) for name, (r, side, first) in out.items()]


#: Roles a landmark joined by "and" to the one before takes from it when it has no cue of its own.
_SHARED_BY_CONJUNCTS = frozenset({Role.ACROSS, Role.NEXT_TO, Role.BEHIND, Role.IN_FRONT, Role.NEAR, Role.SEEN})
_OWN_CUES = frozenset(Role) - {Role.FROM}
#: Words that may stand between two conjoined landmark names besides "and": their heads and the
#: part named of the second ("between the X building and the track of Y").
_CONJUNCT_FILLERS = frozenset(
    {
        *_DETS,
        *ROAD_NOUNS,
        *LOT_WORDS,
        "of",
        "car",
        "building",
        "buildings",
        "store",
        "shop",
        "site",
        "grounds",
        "track",
        "field",
    }
)


def _conjoined(words: Sequence[str], prev_end: int, start: int) -> bool:
    """ "A and B", "the A building and the track of B": B is joined to A by "and"."""
    span = words[prev_end:start]
    return 0 < len(span) <= 7 and span.count("and") == 1 and all(w == "and" or w in _CONJUNCT_FILLERS for w in span)


def _resolve_road_anaphora(
    words: Sequence[str],
    mentions: Sequence[Mention],
    out: dict[str, tuple[set[Role], str | None, int]],
    roads: Mapping[str, bool],
) -> None:
    """ "…at the end of X. It is on the right side of the road": the side is X's, the road last named
    before the phrase (or the only road named) — when X has no side of its own."""
    named = [m for m in mentions if roads.get(m.name)]
    for i, side in anaphoric_sides(words, 0, len(words)):
        before = [m for m in named if m.end <= i]
        road = before[-1].name if before else (named[0].name if len({m.name for m in named}) == 1 else None)
        if road is None or out[road][1] is not None:
            continue
        roles, _, first = out[road]
        out[road] = (roles | {Role.SIDE}, side, first)


def _counted_from_side(words: Sequence[str], i: int, floor: int) -> bool:
    """The side word before a mention follows "from": "… from the top of X", "from the left of X"."""
    j = i
    while j > floor and words[j - 1] in ("the", "a", "an", "its", "of", "side", "end", "part", "edge"):
        j -= 1
    k = j - 1  # the side word
    while k > floor and words[k - 1] in _INTENSIFIERS:
        k -= 1  # "from the very right of X"
    if k - 1 >= floor and words[k - 1] == "from":
        return True
    return k - 2 >= floor and words[k - 2 : k] == ["from", "the"]


_INTENSIFIERS = frozenset({"very", "far", "extreme", "utmost"})


def _counted_from_corner(words: Sequence[str], i: int, floor: int) -> bool:
    """ "… from the corner with X" / "from the corner of A and X": the count starts at that corner."""
    lo = max(floor, i - 8)
    for f in range(lo, i - 1):
        if words[f] != "from" or (f > floor and words[f - 1] in ("across", "away")):
            continue  # "across from the corner of X" is no count from it
        if any(w in ("corner", "junction", "intersection") for w in words[f + 1 : i]):
            return True
    return False
