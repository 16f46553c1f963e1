"""Where a vehicle target stands and which vehicles are said of a building target: a driveway, a
named or unnamed parking lot, "with a white car in the driveway"."""

from __future__ import annotations

from services.reasoner.opchain import LandmarkRole, Role
from services.reasoner.parsing.colors import body_colors, groups
from services.reasoner.parsing.front import at_its_front
from services.reasoner.parsing.objects import ObjMention, premodifier_start
from services.reasoner.parsing.relations import cue_before
from services.reasoner.parsing.scope import Scope
from shared.schemas.vocab import VEHICLE_CLASSES, Color, ObjectClass, Relation


def in_a_driveway(scope: Scope, t: ObjMention | None) -> bool:
    """A vehicle "in a driveway" / "in front of a house" (not on the road, not in a lot)."""
    if t is None or t.cls not in VEHICLE_CLASSES:
        return False
    if "driveway" in scope.words or "driveways" in scope.words:
        return True
    return any(
        o.cls is ObjectClass.BUILDING
        and o.head != t.head
        and cue_before(scope.words, o.start, scope.sentence(o.start)[0]) is Relation.IN_FRONT_OF
        for o in scope.objs
    )


def in_a_named_lot(t: ObjMention | None, roles: dict[str, LandmarkRole]) -> bool:
    """A vehicle in a parking lot named by (or belonging to) a landmark."""
    return t is not None and t.cls in VEHICLE_CLASSES and any(r.has(Role.IN) for r in roles.values())


def in_an_unnamed_lot(scope: Scope, t: ObjMention | None) -> bool:
    """A vehicle "in a parking lot" that names no landmark for the lot."""
    if t is None or t.cls not in VEHICLE_CLASSES:
        return False
    w, heads = scope.words, scope.heads
    a, b = scope.sentence(t.start)
    return any(
        o.cls is ObjectClass.PARKING_LOT
        and a <= o.start < b
        and cue_before(w, premodifier_start(w, o, a, heads - {o.head}), a) is Relation.INSIDE
        for o in scope.objs
    )


def vehicles_said_of(scope: Scope, t: ObjMention | None) -> tuple[tuple[ObjectClass, Color | None], ...]:
    """A building "with a white car in the driveway" / "There is a gray car parked in front of it":
    vehicles said of the target — in its own sentence, or in one about "it" ("The house to the right
    of it has a red car in the driveway" is about another house)."""
    if t is None or t.cls is not ObjectClass.BUILDING:
        return ()
    w, heads = scope.words, scope.heads
    target_sentence = scope.sentence(t.start)
    out: list[tuple[ObjectClass, Color | None]] = []
    for o in scope.objs:
        if o.head == t.head or o.cls not in VEHICLE_CLASSES:
            continue
        a, b = scope.sentence(o.start)
        said = w[a:b]
        if "driveway" not in said and "driveways" not in said and not at_its_front(said):
            continue
        p = premodifier_start(w, o, a, heads - {o.head})
        about_it = (
            said[:1] in (["it"], ["its"])
            or said[:2] in (["there", "is"], ["there", "are"])
            or (p == a and at_its_front(said))  # "A black car sits out front (of it)."
        )
        if (a, b) != target_sentence and not about_it:
            continue
        colours = body_colors(groups(w, p, o.start))
        out.append((o.cls, colours[0] if colours else None))
    return tuple(out[:2])
