"""Sentence structure the cue tables cannot see: which head a phrase attaches to, and counts with frames.

* **Attachment.** A prepositional phrase attaches to the nearest head noun before it: in "behind the
  back yards of the houses on X" the houses are on X, not the target; the target is *behind* them, so
  X is what the target is behind (not the road it fronts). Likewise "across from the houses along X".
  What is in front of or next to a head on a *road* stands along that road too ("a car parked in
  front of a house on X" is on X's frontage), so a road keeps its "on" there.
* **Counts.** :func:`counts_with_frames` adds what :mod:`.frames` reads (egocentric frames, extremes,
  counts from the other end or from a house, a first house at a corner) to the plain counts of
  :mod:`.ordinals`, and returns why a count it found could not be expressed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

from services.reasoner.opchain import LandmarkRole, Ordinal, Role
from services.reasoner.parsing.frames import extreme, from_house, hand_sides, travel_frame, uncountable
from services.reasoner.parsing.landmarks import Mention
from services.reasoner.parsing.lexicon import ORDINALS
from services.reasoner.parsing.objects import ObjMention, premodifier_start
from services.reasoner.parsing.ordinals import Counts
from services.reasoner.parsing.relations import cue_before
from services.reasoner.parsing.road_counts import RoadCount
from shared.schemas.vocab import ObjectClass, Relation

#: Reads a count along a road from its end or corner from the (masked) words.
RoadCounter = Callable[[Sequence[str]], RoadCount | None]

#: The target's relation to a head noun → its role towards the landmark that head is on.
_PASSED_ON: dict[Relation, Role] = {
    Relation.BEHIND: Role.BEHIND,
    Relation.NEXT_TO: Role.NEXT_TO,
    Relation.ACROSS_FROM: Role.ACROSS,
    Relation.IN_FRONT_OF: Role.IN_FRONT,
}
_LOCATIVE = frozenset({"on", "along", "off"})
#: Relations to a head that put the target on the head's road as well (its frontage).
_ALONG_ITS_ROAD = frozenset({Relation.IN_FRONT_OF, Relation.NEXT_TO})
_DETS = frozenset({"the", "a", "an", "its", "this", "that"})
_CLAUSE_END = frozenset({".", ";", ",", "!", "?", "which", "that", "it", "who"})


def reattach(
    words: Sequence[str],
    mentions: Sequence[Mention],
    objs: Sequence[ObjMention],
    target: ObjMention | None,
    roles: Mapping[str, LandmarkRole],
    sentence_of: Callable[[int], tuple[int, int]],
    is_road: Callable[[str], bool] = lambda _: False,
) -> dict[str, LandmarkRole]:
    """Roles with each "on X" moved to the head noun it attaches to (see the module docstring)."""
    out = dict(roles)
    if target is None:
        return out
    heads = {o.head for o in objs}
    for m in mentions:
        role = out.get(m.name)
        if role is None or not role.has(Role.ON):
            continue
        j = m.start
        while j > 0 and words[j - 1] in _DETS:
            j -= 1
        if j == 0 or words[j - 1] not in _LOCATIVE:
            continue
        a, _ = sentence_of(m.start)
        head = _nearest_head(words, objs, j - 1, a)
        if head is None or head.head == target.head or head.start < target.start:
            continue
        cue = cue_before(words, premodifier_start(words, head, a, heads - {head.head}), a)
        passed = _PASSED_ON.get(cue) if cue is not None else None
        if passed is None or (cue in _ALONG_ITS_ROAD and is_road(m.name)):
            continue
        out[m.name] = replace(role, roles=(role.roles - {Role.ON}) | {passed})
    return out


def egocentric_sides(
    words: Sequence[str],
    sents: Sequence[tuple[int, int]],
    landmark_at: Callable[[int], str | None],
    roles: Mapping[str, LandmarkRole],
) -> dict[str, LandmarkRole]:
    """Roles with "on your left as you come along X from its east end" as X's south side."""
    out = dict(roles)
    for road, side in hand_sides(words, sents, landmark_at):
        role = out.get(road)
        if role is None or role.side is not None:
            continue
        out[road] = replace(role, roles=role.roles | {Role.SIDE}, side=side)
    return out


def _nearest_head(words: Sequence[str], objs: Sequence[ObjMention], i: int, floor: int) -> ObjMention | None:
    """The object mention ending closest before token ``i`` in its clause."""
    best: ObjMention | None = None
    for o in objs:
        if floor <= o.head < i and (best is None or o.head > best.head):
            best = o
    if best is None or any(w in _CLAUSE_END for w in words[best.end : i]):
        return None
    return best


def counts_with_frames(
    words: Sequence[str],
    sents: Sequence[tuple[int, int]],
    landmark_at: Callable[[int], str | None],
    base: Counts,
    corner_origin: str | None,
    along: RoadCounter | None = None,
    along_default: RoadCounter | None = None,
) -> tuple[Counts, list[str]]:
    """The counts with frames of reference applied, and the reasons a found count was not.

    ``along``: reads a count along a road from its end or corner (:mod:`.road_counts`), tried after
    a count from a house and before an extreme ("the second to last house on X" is counted from X's
    end, not from the right of the candidates).
    """
    reasons: list[str] = []
    objects = base.objects
    counted: ObjectClass | None = None
    frame = travel_frame(words, sents, landmark_at)
    if frame is not None and frame.ordinal is not None:
        f = frame.ordinal
        if objects is None or objects.from_landmark in (None, f.from_landmark):
            position = objects.position if objects is not None else f.position
            objects = replace(f, position=position)
    if objects is None:
        objects = from_house(words, landmark_at) or _first_at_corner(words, corner_origin)
    if objects is None and along is not None:
        on_road = along(words)
        if on_road is not None:
            objects, counted = on_road.ordinal, on_road.counted
            reasons += [on_road.reason] if on_road.reason else []
    if objects is None and not reasons:
        objects = extreme(words)
    if objects is None and not reasons and along_default is not None:
        on_road = along_default(words)  # "the third house on X": from where one enters X
        if on_road is not None:
            objects, counted = on_road.ordinal, on_road.counted
            reasons += [on_road.reason] if on_road.reason else []
    if objects is None:
        if frame is not None and frame.reason is not None:
            reasons.append(frame.reason)
        why = None if reasons else uncountable(words)
        if why is not None:
            reasons.append(why)
    return Counts(objects, base.row or _lane_row(words), counted), reasons


def _first_at_corner(words: Sequence[str], corner_origin: str | None) -> Ordinal | None:
    """ "the first house at the corner of X and Y": the first counted from the corner road."""
    if corner_origin is None:
        return None
    for i, w in enumerate(words):
        if w in ORDINALS and any(x in ("corner", "junction", "intersection") for x in words[i + 1 : i + 7]):
            return Ordinal(ORDINALS[w], from_landmark=corner_origin)
    return None


def _lane_row(words: Sequence[str]) -> Ordinal | None:
    """ "in the middle lane" of a car park: its middle row."""
    if "parking" not in words and "lot" not in words:
        return None
    for i, w in enumerate(words[:-1]):
        if w in ("middle", "centre", "center", "central") and words[i + 1] in ("lane", "aisle", "bay"):
            return Ordinal("middle", "top", "row")
    return None
