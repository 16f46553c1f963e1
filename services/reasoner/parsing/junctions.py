"""Corners named by the roads that meet there, without the words "corner of": "where A meets B", "the
A/B junction", "where A and B meet", "the intersection point of two roads named A and B", "on A and
B", "on the A/B".

Both roads are corner roads (:attr:`Role.CORNER`), as in "the corner of A and B": the chain then ends
nearest to where they meet, and a count from the corner starts at the other road. The rule is the
phrase's structure, not a cue list: two road names joined by one coordinator ("and", "/", "&") are
one place when the pair is the subject of a meeting verb, the complement of a junction noun a few
words before it, or the object of a place preposition ("on", "at") — a building on two roads stands
where they meet; a target on each says so with a noun of its own between the names.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

from services.reasoner.opchain import LandmarkRole, Role
from services.reasoner.parsing.landmarks import Mention

#: Verbs of one road meeting another ("where Elm Way joins Oak Road", "where A and B meet").
MEET_VERBS = frozenset(
    {"meets", "meet", "joins", "join", "crosses", "cross", "intersects", "intersect", "hits", "reaches"}
)
_JUNCTION_NOUNS = frozenset({"junction", "corner", "intersection", "crossroads", "crossing"})
_COORDINATORS = frozenset({"and", "/", "&"})
_PLACE_PREPOSITIONS = frozenset({"on", "at"})
_DETS = frozenset({"the", "a", "an"})
#: How far before the pair a junction noun may stand ("the intersection point of two roads named").
JUNCTION_NOUN_REACH = 8


def meeting_corners(
    words: Sequence[str],
    mentions: Sequence[Mention],
    roles: Mapping[str, LandmarkRole],
    is_road: Callable[[str], bool],
) -> dict[str, LandmarkRole]:
    """Roles with both roads of a junction named by its roads made corner roads."""
    out = dict(roles)
    previous_end = 0
    for a, b in itertools.pairwise(mentions):
        if a.name != b.name and is_road(a.name) and is_road(b.name) and _one_place(words, a, b, previous_end):
            for name in (a.name, b.name):
                role = out.get(name)
                if role is not None and not role.has(Role.CORNER):
                    out[name] = replace(role, roles=role.roles | {Role.CORNER})
        previous_end = a.end
    return out


def _one_place(words: Sequence[str], a: Mention, b: Mention, previous_end: int) -> bool:
    """Do the mentions ``a`` then ``b`` name the place where the two roads meet?"""
    between = [w for w in words[a.end : b.start] if w not in _DETS]
    if len(between) == 1 and between[0] in MEET_VERBS:  # "where A meets B"
        return True
    if len(between) != 1 or between[0] not in _COORDINATORS:
        return False
    after = words[b.end] if b.end < len(words) else ""
    if after in MEET_VERBS or (between == ["/"] and after in _JUNCTION_NOUNS):  # "A and B meet", "the A/B junction"
        return True
    j = a.start
    while j > 0 and words[j - 1] in _DETS:
        j -= 1
    if j > 0 and words[j - 1] in _PLACE_PREPOSITIONS:  # "on A and B", "at the A/B"
        return True
    lead = words[max(previous_end, a.start - JUNCTION_NOUN_REACH) : a.start]  # no other landmark in between
    return any(w in _JUNCTION_NOUNS for w in lead) and "of" in lead  # "the intersection (point) of ... A and B"
