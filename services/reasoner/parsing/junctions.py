"""Corners named by the roads that meet there, without the word "corner of": "where A meets B", "the
A/B junction", "where A crosses B".

Both roads are corner roads (:attr:`Role.CORNER`), as in "the corner of A and B": the chain then ends
nearest to where they meet, and a count from the corner starts at the other road.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

from services.reasoner.opchain import LandmarkRole, Role
from services.reasoner.parsing.landmarks import Mention

#: Verbs of one road meeting another ("where Elm Way joins Oak Road").
MEET_VERBS = frozenset({"meets", "meet", "joins", "join", "crosses", "cross", "intersects", "hits", "reaches"})
_JUNCTION_NOUNS = frozenset({"junction", "corner", "intersection", "crossroads", "crossing"})
_DETS = frozenset({"the", "a", "an"})


def meeting_corners(
    words: Sequence[str],
    mentions: Sequence[Mention],
    roles: Mapping[str, LandmarkRole],
    is_road: Callable[[str], bool],
) -> dict[str, LandmarkRole]:
    """Roles with both roads of "where A meets B" / "the A/B junction" made corner roads."""
    out = dict(roles)
    for a, b in itertools.pairwise(mentions):
        if a.name == b.name or not (is_road(a.name) and is_road(b.name)):
            continue
        between = [w for w in words[a.end : b.start] if w not in _DETS]
        meets = len(between) == 1 and between[0] in MEET_VERBS
        slash = between == ["/"] and b.end < len(words) and words[b.end] in _JUNCTION_NOUNS
        if not (meets or slash):
            continue
        for name in (a.name, b.name):
            role = out.get(name)
            if role is not None and not role.has(Role.CORNER):
                out[name] = replace(role, roles=role.roles | {Role.CORNER})
    return out
