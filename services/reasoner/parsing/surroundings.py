"""The objects around the target, each with the relation cue in front of it ("between a red and a
white car", "a black car with a red car")."""

from __future__ import annotations

from services.reasoner.parsing.colors import ColorGroup, body_colors, groups, part_colors
from services.reasoner.parsing.objects import ObjMention, part_within, premodifier_start, right_extent
from services.reasoner.parsing.relations import cue_after, cue_before
from services.reasoner.parsing.roles import second_of_between
from services.reasoner.parsing.scope import Scope
from shared.schemas.instruction import Surrounding
from shared.schemas.vocab import VEHICLE_CLASSES, Color, ObjectClass, Relation

MAX_SURROUNDINGS = 16


def surroundings(scope: Scope, t: ObjMention | None, members: set[int]) -> list[Surrounding]:
    """Every other object mention but the target and the members it enumerates, once per (class,
    colours, relation)."""
    w, heads = scope.words, scope.heads
    out: list[Surrounding] = []
    seen: set[tuple[ObjectClass, tuple[Color, ...], Relation | None]] = set()
    last_rel: Relation | None = None
    last_sentence = -1
    for o in scope.objs:
        if (t is not None and o.head == t.head) or o.head in members:
            continue
        a, _ = scope.sentence(o.start)
        if a != last_sentence:
            last_rel, last_sentence = None, a
        p = premodifier_start(w, o, a, heads - {o.head})
        q = p
        while q < o.start and w[q] in ("and", ",", "or"):
            q += 1
        rel = cue_before(w, p, a) if q == p else None
        conjunct = "and" in w[p:q] or (p > a and w[p - 1] == "and")  # "between a red and a white car"
        if rel is None and conjunct and (last_rel is Relation.BETWEEN or second_of_between(w, p, a)):
            rel = Relation.BETWEEN  # "between Greggs and the track": the second of the pair
        if rel is None and o.cls in VEHICLE_CLASSES and t is not None and t.cls in VEHICLE_CLASSES:
            # a vehicle beside the target vehicle (a house's vehicles are what :func:`vehicles_said_of` reads)
            rel = cue_after(w, o.end, scope.sentence(o.start)[1])
            if rel is None and p > a and w[p - 1] == "with":
                rel = Relation.NEXT_TO  # "a black car with a red car (in the same driveway)"
        if rel is Relation.ON_ROAD and o.cls is not ObjectClass.ROAD:
            rel = Relation.NEAR
        last_rel = rel
        colours = seen_colours(w, o, q, scope.sentence(o.start)[1], heads - {o.head})
        key = (o.cls, colours, rel)
        if key in seen:
            continue
        seen.add(key)
        out.append(Surrounding(object_class=o.cls, colors=list(colours)[:8], relation=rel))
        if len(out) >= MAX_SURROUNDINGS:
            break
    return out


def seen_colours(words: list[str], o: ObjMention, start: int, ceiling: int, heads: set[int]) -> tuple[Color, ...]:
    """A reference object's colours as the chain can check them: from the air a building's colour
    is its roof's, so a building's roof colours come first ("a white-roofed house", "a house with
    a grey roof"), then its body's ("the red-brick building"); anything else, its body's.

    Its phrase is its pre-modifiers from ``start`` and the ``with ... roof`` modifiers after it;
    a colour after it that names no part ("a house with a red car") belongs to another object."""
    found: list[ColorGroup] = groups(words, start, o.start)
    end = right_extent(words, o, ceiling, heads)
    for g in groups(words, o.end, end):
        part = g.part or part_within(words, g.end, end, 4)
        if part is not None:
            found.append(ColorGroup(g.colors, g.start, g.end, part))
    body = body_colors(found)
    if o.cls is ObjectClass.BUILDING:
        return tuple(dict.fromkeys([*part_colors(found, "roof"), *body]))[:8]
    return tuple(body)[:8]
