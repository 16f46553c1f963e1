"""What a person on the ground sees: egocentric frames of travel and the form of a house.

A voice that says "the second house on your left as you turn into Linden Close from Maple Road"
needs three facts the checker already proves in allocentric terms (``nth_from_corner``,
``road_side``, ``fronts``) plus one it does not state, the direction of travel. The direction comes
from geometry here: along the road's axis, from its junction with the other road towards the
target. Left and right then follow from that heading and from which side of the road's centre line
the target stands. Anything that cannot be read cleanly (a road with no axis, a target whose
recorded side disagrees with its position) gives ``None`` and the voice says it allocentrically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from services.simulator.synth.checker import GroundTruth
from services.simulator.world import GroundTruthObject
from shared.geometry import COMPASS_VECTORS
from shared.schemas.vocab import ObjectClass

#: A junction this close to a road's end leaves one way to go: "turn in from X" needs no heading.
END_M = 12.0
#: Gap between two house footprints below which they share a wall.
PARTY_WALL_M = 0.6
_HEADINGS = {("h", 1.0): "east", ("h", -1.0): "west", ("v", 1.0): "north", ("v", -1.0): "south"}
_SIDES = {"h": ("north", "south"), "v": ("east", "west")}


@dataclass(frozen=True, slots=True)
class Travel:
    """A way along ``road``: the heading, and the hand the target is on for someone going that way."""

    road: str
    heading: str
    hand: str  # "left" | "right"
    #: The road one turns in from (``None``: come in from the map's edge at the start of the heading).
    from_road: str | None = None
    #: True when ``from_road`` meets ``road`` at its end, so turning in leaves one way to go.
    at_end: bool = False


def hand_of(heading: str, side: str) -> str:
    """ "left" or "right": where compass ``side`` of a road lies for someone heading ``heading``."""
    hx, hy = COMPASS_VECTORS[heading]
    sx, sy = COMPASS_VECTORS[side]
    return "left" if -hy * sx + hx * sy > 0 else "right"


def _road_axis(gt: GroundTruth, road: str) -> tuple[GroundTruthObject, str] | None:
    r = gt.named.get(road)
    if r is None or r.object_class is not ObjectClass.ROAD or r.attr("axis") not in ("h", "v"):
        return None
    return r, str(r.attr("axis"))


def _extent(r: GroundTruthObject, axis: str) -> tuple[float, float]:
    vals = [p.x if axis == "h" else p.y for p in r.polygon]
    return min(vals), max(vals)


def road_side_checked(gt: GroundTruth, o: GroundTruthObject, road: str) -> str | None:
    """The target's recorded side of ``road`` when its position agrees with it, else ``None``."""
    found = _road_axis(gt, road)
    side = o.attr("road_side")
    if found is None or o.attr("road") != road:
        return None
    r, axis = found
    if side not in _SIDES[axis]:
        return None
    centre = r.attr("center")
    if not isinstance(centre, (int, float)):
        return None
    offset = (o.position.y if axis == "h" else o.position.x) - float(centre)
    positive = "north" if axis == "h" else "east"
    return str(side) if (offset > 0) == (side == positive) else None


def towards(gt: GroundTruth, o: GroundTruthObject, road: str, from_road: str) -> Travel | None:
    """Turning into ``road`` from ``from_road`` and heading for ``o`` (the way houses are counted)."""
    found = _road_axis(gt, road)
    j = gt.junction(road, from_road)
    side = road_side_checked(gt, o, road)
    if found is None or j is None or side is None:
        return None
    r, axis = found
    j_along = float(j.x) if axis == "h" else float(j.y)
    d = (o.position.x if axis == "h" else o.position.y) - j_along
    if abs(d) < 1.0:
        return None
    sign = math.copysign(1.0, d)
    heading = _HEADINGS[(axis, sign)]
    lo, hi = _extent(r, axis)
    at_end = (j_along - lo if sign > 0 else hi - j_along) < END_M
    return Travel(road, heading, hand_of(heading, side), from_road, at_end)


def along(gt: GroundTruth, o: GroundTruthObject, road: str, crossings: list[str], pick: int) -> Travel | None:
    """Some way along ``road`` (any way serves ``road_side``): from a road meeting it at an end when
    there is one, else from the map's edge; ``pick`` chooses among the ways."""
    found = _road_axis(gt, road)
    side = road_side_checked(gt, o, road)
    if found is None or side is None:
        return None
    r, axis = found
    lo, hi = _extent(r, axis)
    ways: list[Travel] = []
    for name in crossings:
        j = gt.junction(road, name)
        if j is None:
            continue
        j_along = float(j.x) if axis == "h" else float(j.y)
        for sign, gap in ((1.0, j_along - lo), (-1.0, hi - j_along)):
            if gap < END_M:
                heading = _HEADINGS[(axis, sign)]
                ways.append(Travel(road, heading, hand_of(heading, side), name, True))
    if not ways:
        for sign in (1.0, -1.0):
            heading = _HEADINGS[(axis, sign)]
            ways.append(Travel(road, heading, hand_of(heading, side)))
    return ways[pick % len(ways)]


def house_form(gt: GroundTruth, o: GroundTruthObject) -> str:
    """``detached``, ``semi``, ``end`` (of a terrace) or ``terrace``, from the walls it shares."""
    shape = gt.shape(o)
    road = o.attr("road")

    def attached(h: GroundTruthObject) -> list[GroundTruthObject]:
        s = gt.shape(h)
        return [
            v
            for v in gt.objects
            if v.id != h.id
            and v.object_class is ObjectClass.BUILDING
            and v.attr("kind") == "house"
            and v.attr("road") == road
            and s.distance(gt.shape(v)) < PARTY_WALL_M
        ]

    if o.attr("kind") != "house" or shape.is_empty:
        return "detached"
    mine = attached(o)
    if not mine:
        return "detached"
    if len(mine) >= 2:
        return "terrace"
    return "semi" if len(attached(mine[0])) == 1 else "end"
