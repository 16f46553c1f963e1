"""Operation chains for the memory service, built from a parse (the offline Localize query).

The chain reads like the paper's appendix: the anchoring landmark, the objects related to it, the
target's class, then what pins it down, strict filters first and the final pick last:

1. **candidates** from the anchor by the target's relation to it: the vehicles *on* a road
   (``contains``), the ones in its driveways or the houses fronting it (``adjacent_to``), the cars in
   *its* parking lot (the lot nearest to it, then what that lot contains), what lies across the road
   from it, or everything around it when a side of it is named;
2. the target's **class**, then its **colour** (a building's is its roof's) — unless something is
   counted, because "the 6th house from the corner" counts every house: then the colour comes after
   the count, as its check;
3. the **other landmarks** the text names, each as a strict filter: the road the target is on or
   fronts, the side of a landmark it is on, in front of / behind / across from / next to it;
4. "in a driveway" (next to a building), the **row** of a parking lot, an **ordinal** (from a side,
   or from a landmark: "the 5th house from Marsh Grove" counts along the road the target fronts);
5. the **neighbours** (between two cars, next to a car, a house with a car in its driveway);
6. the final pick: nearest to the corner when the text names one, else nearest to the anchor.

Every chain is validated with :func:`parse_chain` + :func:`bind_chain` before it leaves the reasoner,
so the memory service never sees a chain that does not bind. The memory service relaxes a step that
empties the candidates (and widens a count before it doubts a colour).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from shared.schemas.query import ROAD_SIDES, FilterRelation, Operation, OpMethod, bind_chain, parse_chain
from shared.schemas.vocab import VEHICLE_CLASSES, Color, EdgeRelation, ObjectClass, Relation

_NEAR = (EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO, EdgeRelation.NEAR_CORNER)
_AROUND = (EdgeRelation.ADJACENT_TO, *(r for r in EdgeRelation if r.value.endswith("_of") and r.value != "part_of"))

#: Relation of the target to its anchoring landmark → edge relations to follow from the landmark
#: (used when the parse carries no landmark roles, e.g. an LLM's parse merged with the offline one).
CHILD_RELATIONS: dict[Relation | None, tuple[EdgeRelation, ...]] = {
    None: _NEAR,
    Relation.INSIDE: (EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO),
    Relation.ON_ROAD: (EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO),
    Relation.NEXT_TO: _NEAR,
    Relation.NEAR: _NEAR,
    Relation.IN_FRONT_OF: _NEAR,
    Relation.BEHIND: _NEAR,
    Relation.BETWEEN: _NEAR,
    Relation.LEFT_OF: _NEAR,
    Relation.RIGHT_OF: _NEAR,
    Relation.ORDINAL: _NEAR,
    Relation.ROW: _NEAR,
    Relation.EDGE_OF_MAP: _NEAR,
    Relation.CORNER: (EdgeRelation.NEAR_CORNER, EdgeRelation.ADJACENT_TO, EdgeRelation.CONTAINS),
    Relation.ACROSS_FROM: (EdgeRelation.ACROSS_FROM, EdgeRelation.ADJACENT_TO, EdgeRelation.NEAR_CORNER),
    Relation.NORTH_OF: (
        EdgeRelation.NORTH_OF,
        EdgeRelation.NORTHEAST_OF,
        EdgeRelation.NORTHWEST_OF,
        EdgeRelation.ADJACENT_TO,
    ),
    Relation.SOUTH_OF: (
        EdgeRelation.SOUTH_OF,
        EdgeRelation.SOUTHEAST_OF,
        EdgeRelation.SOUTHWEST_OF,
        EdgeRelation.ADJACENT_TO,
    ),
    Relation.EAST_OF: (
        EdgeRelation.EAST_OF,
        EdgeRelation.NORTHEAST_OF,
        EdgeRelation.SOUTHEAST_OF,
        EdgeRelation.ADJACENT_TO,
    ),
    Relation.WEST_OF: (
        EdgeRelation.WEST_OF,
        EdgeRelation.NORTHWEST_OF,
        EdgeRelation.SOUTHWEST_OF,
        EdgeRelation.ADJACENT_TO,
    ),
}

#: Side words of the parse → the relation of the target to the landmark.
SIDE_RELATIONS: dict[str, Relation] = {
    "north": Relation.NORTH_OF,
    "south": Relation.SOUTH_OF,
    "east": Relation.EAST_OF,
    "west": Relation.WEST_OF,
}
COMPASS_SIDES = frozenset({"north", "south", "east", "west", "northeast", "northwest", "southeast", "southwest"})

#: A surrounding's relation tag → the neighbour relation of ``filter_by_relation``.
NEIGHBOUR_RELATIONS: dict[Relation, FilterRelation] = {
    Relation.NEXT_TO: FilterRelation.ADJACENT_TO,
    Relation.NEAR: FilterRelation.NEAR,
    Relation.IN_FRONT_OF: FilterRelation.NEAR,
    Relation.BEHIND: FilterRelation.NEAR,
    Relation.ACROSS_FROM: FilterRelation.ACROSS_FROM,
    Relation.ROW: FilterRelation.SAME_ROW,
    Relation.NORTH_OF: FilterRelation.NORTH_OF,
    Relation.SOUTH_OF: FilterRelation.SOUTH_OF,
    Relation.EAST_OF: FilterRelation.EAST_OF,
    Relation.WEST_OF: FilterRelation.WEST_OF,
}
_NEIGHBOUR_CLASSES = frozenset({ObjectClass.CAR, ObjectClass.VAN_TRUCK, ObjectClass.BUILDING})


class Role(StrEnum):
    """What a mentioned landmark is to the target (:mod:`services.reasoner.parsing.roles`)."""

    ON = "on"  # on or along it (a road the target is on, or fronts)
    IN = "in"  # in it or in its parking lot
    NEXT_TO = "next_to"
    ACROSS = "across"
    IN_FRONT = "in_front_of"
    BEHIND = "behind"
    SIDE = "side"  # on a compass side of it (``LandmarkRole.side``)
    CORNER = "corner"  # one of the two roads of a corner or junction the target is near
    FROM = "from"  # what a count starts from
    NEAR = "near"
    BETWEEN = "between"  # one of the two landmarks the target lies between
    SEEN = "seen"  # named as what is seen from the target ("…, across is X"): a check, not the anchor
    END = "end"  # at (near, towards) the end of a road


@dataclass(frozen=True, slots=True)
class LandmarkRole:
    name: str
    roles: frozenset[Role]
    side: str | None = None  # compass side of the target relative to the landmark
    first: int = 0  # token index of the first mention

    def has(self, role: Role) -> bool:
        return role in self.roles


@dataclass(frozen=True, slots=True)
class Ordinal:
    position: int | str  # 1-based, or "first" / "middle" / "last"
    from_side: str = "left"
    unit: str = "object"
    from_landmark: str | None = None  # counted by distance from this landmark ("from the corner with X")
    travel_side: str | None = None  # "on the left if you come from X": the traveller's hand along ``along``
    along: str | None = None  # the road counted along (else the road the target is on, when it is the anchor)


@dataclass(frozen=True, slots=True)
class ChainSpec:
    """What a chain is built from (the parse, flattened)."""

    target_class: ObjectClass
    generic_vehicle: bool = False  # "the white vehicle": car or van (the query's "vehicle" class)
    target_colors: tuple[Color, ...] = ()
    roof_colors: tuple[Color, ...] = ()
    primary: str | None = None
    primary_relation: Relation | None = None
    primary_side: str | None = None
    neighbours: tuple[tuple[Relation, ObjectClass, Color | None], ...] = ()
    ordinal: Ordinal | None = None
    roles: tuple[LandmarkRole, ...] = ()  # every mentioned landmark's relation to the target
    row: Ordinal | None = None  # "the northernmost row", "the 2nd row from the top"
    driveway: bool = False  # a vehicle "in a driveway", "in front of a house"
    in_lot: bool = False  # a vehicle "in the parking lot of X"
    in_a_lot: bool = False  # a vehicle "in a parking lot" (no landmark named for the lot)
    has: tuple[tuple[ObjectClass, Color | None], ...] = ()  # "a house with a white car in the driveway"
    #: what ``ordinal`` counts when not the target: "the car in front of the 2nd house from the end
    #: of X" counts houses on X, and the target is at the house counted
    counted: ObjectClass | None = None

    @property
    def vehicle(self) -> bool:
        return self.generic_vehicle or self.target_class in VEHICLE_CLASSES

    def role(self, name: str | None) -> LandmarkRole | None:
        return next((r for r in self.roles if r.name == name), None) if name else None


def _op(method: OpMethod, *args: Any, **kwargs: Any) -> Operation:
    return Operation(method=method, args=list(args), kwargs=kwargs)


def _children(*rels: EdgeRelation) -> Operation:
    return _op(OpMethod.GET_CHILD_NODES, relation_type=[r.value for r in rels])


def _landmark_filter(relation: FilterRelation, name: str) -> Operation:
    return _op(OpMethod.FILTER_BY_RELATION, relation=relation.value, landmark=name[:200])


def target_color(spec: ChainSpec) -> Color | None:
    """The colour to filter on: from the air a building's colour is its roof's."""
    if spec.target_class is ObjectClass.BUILDING and spec.roof_colors:
        return spec.roof_colors[0]
    return spec.target_colors[0] if spec.target_colors else None


def build_chain(spec: ChainSpec) -> list[Operation]:
    ops: list[Operation] = []
    primary = spec.role(spec.primary)
    if spec.counted is not None and spec.ordinal is not None and spec.primary:
        return validate(_at_counted(spec))
    if spec.primary:
        ops.append(_op(OpMethod.GET_GEONODE_BY_NAME, spec.primary[:200]))
        ops.extend(_candidates(spec, primary))
    ops.append(_op(OpMethod.FILTER_BY_CLASS, "vehicle" if spec.generic_vehicle else spec.target_class.value))
    colour = target_color(spec)
    counted = spec.ordinal is not None or spec.row is not None
    colour_op = None if colour is None else _op(OpMethod.FILTER_BY_ATTRIBUTE, "color", colour.value)
    if colour_op is not None and not counted:
        ops.append(colour_op)
    ops.extend(_landmark_filters(spec))
    if spec.driveway and spec.vehicle:
        ops.append(_op(OpMethod.FILTER_BY_RELATION, relation=FilterRelation.ADJACENT_TO.value, object_class="building"))
    elif spec.in_a_lot and spec.vehicle and not spec.in_lot:
        ops.append(_op(OpMethod.FILTER_BY_RELATION, relation=FilterRelation.INSIDE.value, object_class="parking_lot"))
    if spec.row is not None:
        ops.append(_op(OpMethod.SELECT_ORDINAL, spec.row.position, spec.row.from_side, "row"))
    if spec.ordinal is not None:
        ops.append(_ordinal_op(spec, spec.ordinal))
    if colour_op is not None and counted:
        ops.append(colour_op)
    mixed = _between_landmark_and_object(spec)
    if mixed is not None:
        ops.append(mixed)
    neighbours = [n for n in spec.neighbours if mixed is None or n[0] is not Relation.BETWEEN]
    ops.extend(_neighbour_ops(neighbours, spec.vehicle))
    ops.extend(_has_ops(spec))
    ops.append(_final(spec))
    return validate(ops)


def _at_counted(spec: ChainSpec) -> list[Operation]:
    """The target at a counted reference: count the reference objects along the anchor road, then
    take the target's class among the objects next to the one counted ("the black car in front of
    the second building from the end of X": the buildings fronting X, the second from its end, the
    cars adjacent to it)."""
    assert spec.counted is not None and spec.ordinal is not None and spec.primary is not None
    ops = [
        _op(OpMethod.GET_GEONODE_BY_NAME, spec.primary[:200]),
        _children(EdgeRelation.ADJACENT_TO, EdgeRelation.CONTAINS),
        _op(OpMethod.FILTER_BY_CLASS, spec.counted.value),
        _landmark_filter(FilterRelation.FRONTS, spec.primary),
        _ordinal_op(spec, spec.ordinal),
        _children(EdgeRelation.ADJACENT_TO),
        _op(OpMethod.FILTER_BY_CLASS, "vehicle" if spec.generic_vehicle else spec.target_class.value),
    ]
    colour = target_color(spec)
    if colour is not None:
        ops.append(_op(OpMethod.FILTER_BY_ATTRIBUTE, "color", colour.value))
    if spec.driveway:  # in its driveway: next to a building, not parked on the road by it
        ops.append(_op(OpMethod.FILTER_BY_RELATION, relation=FilterRelation.ADJACENT_TO.value, object_class="building"))
    ops.extend(_neighbour_ops([n for n in spec.neighbours if n[1] is not spec.counted], spec.vehicle))
    ops.append(_final(spec))
    return ops


def _candidates(spec: ChainSpec, primary: LandmarkRole | None) -> list[Operation]:
    """The objects related to the anchor, by the target's relation to it."""
    assert spec.primary is not None
    if primary is None:  # no roles (an LLM's parse): the relation tag decides, as the paper's chains do
        rel = spec.primary_relation
        if spec.primary_side in SIDE_RELATIONS:
            rel = SIDE_RELATIONS[spec.primary_side]
        return [_children(*CHILD_RELATIONS.get(rel, _NEAR))]
    if spec.vehicle and spec.in_lot:
        # Its parking lot: the lot nearest to the anchor (the anchor itself when it is a lot), then its cars.
        return [
            _op(
                OpMethod.GET_CHILD_NODES,
                relation_type=[EdgeRelation.CONTAINS.value, EdgeRelation.ADJACENT_TO.value],
                include_self=True,
            ),
            _op(OpMethod.FILTER_BY_CLASS, "parking_lot"),
            _op(OpMethod.NEAREST_TO, spec.primary[:200]),
            _children(EdgeRelation.CONTAINS),
        ]
    if primary.has(Role.ACROSS) and not primary.has(Role.ON):  # on a road and across from its corner: on it
        return [_children(EdgeRelation.ACROSS_FROM)]
    if primary.has(Role.ON) or primary.has(Role.CORNER):
        if spec.vehicle and spec.driveway:  # in a driveway beside the road
            return [_children(EdgeRelation.ADJACENT_TO)]
        if spec.vehicle and not spec.in_a_lot:  # on it
            return [_children(EdgeRelation.CONTAINS)]
        return [_children(EdgeRelation.ADJACENT_TO, EdgeRelation.CONTAINS)]
    if primary.has(Role.NEXT_TO):  # "beside X, at its back": beside it, the side as a filter
        return [_children(EdgeRelation.ADJACENT_TO, EdgeRelation.CONTAINS)]
    if primary.has(Role.SIDE) or primary.has(Role.IN_FRONT) or primary.has(Role.BEHIND):
        return [_children(*_AROUND)]
    if primary.has(Role.IN):
        return [_children(EdgeRelation.CONTAINS, EdgeRelation.ADJACENT_TO)]
    return [_children(*_NEAR)]


def _landmark_filters(spec: ChainSpec) -> list[Operation]:
    """One strict filter per thing a landmark says about the target (the anchor's side included)."""
    ops: list[Operation] = []
    for r in spec.roles:
        is_primary = r.name == spec.primary
        if r.has(Role.SIDE) and r.side in COMPASS_SIDES:
            ops.append(_landmark_filter(FilterRelation(f"{r.side}_of"), r.name))
        if r.has(Role.IN_FRONT):
            ops.append(_landmark_filter(FilterRelation.IN_FRONT_OF, r.name))
        if r.has(Role.BEHIND):
            ops.append(_landmark_filter(FilterRelation.BEHIND, r.name))
        if r.has(Role.END):
            ops.append(_landmark_filter(FilterRelation.AT_END_OF, r.name))
        if r.has(Role.ON) or (r.has(Role.CORNER) and is_primary and not spec.in_lot):
            if spec.vehicle and (spec.in_lot or spec.in_a_lot):
                pass  # a lot along the road: the lot, not the road, holds it
            elif spec.vehicle and not spec.driveway:
                if not is_primary:
                    ops.append(_landmark_filter(FilterRelation.INSIDE, r.name))
            else:
                ops.append(_landmark_filter(FilterRelation.FRONTS, r.name))
        if is_primary:
            continue
        if r.has(Role.ACROSS):
            ops.append(_landmark_filter(FilterRelation.ACROSS_FROM, r.name))
        if r.has(Role.NEXT_TO):
            ops.append(_landmark_filter(FilterRelation.ADJACENT_TO, r.name))
        pair = between_pair(spec)
        if r.has(Role.BETWEEN) and spec.role(spec.primary) is not None and pair is not None:
            ops.append(
                _op(
                    OpMethod.FILTER_BY_RELATION,
                    relation=FilterRelation.BETWEEN.value,
                    landmark=pair[0][:200],
                    other_landmark=pair[1][:200],
                )
            )
    return ops


def _between_landmark_and_object(spec: ChainSpec) -> Operation | None:
    """ "between the dirt track and X": a named landmark and a described object are the pair (the
    first object said "between" of, with its colour); None when the text names two landmarks, or
    no landmark or no object is said "between"."""
    if between_pair(spec) is not None:
        return None
    named = next((r.name for r in spec.roles if r.has(Role.BETWEEN)), None)
    thing = next((n for n in spec.neighbours if n[0] is Relation.BETWEEN and n[1] is not ObjectClass.ROAD), None)
    if named is None or thing is None:
        return None
    kw: dict[str, Any] = {"relation": FilterRelation.BETWEEN.value, "landmark": named[:200]}
    kw["object_class"] = thing[1].value
    if thing[2] is not None:
        kw["color"] = thing[2].value
    return _op(OpMethod.FILTER_BY_RELATION, **kw)


def between_pair(spec: ChainSpec) -> tuple[str, str] | None:
    """The two landmarks of "between A and B" (the anchor first), when the text names both."""
    named = [r.name for r in spec.roles if r.has(Role.BETWEEN)]
    if len(named) < 2 or spec.primary not in named:
        return None
    other = next(n for n in named if n != spec.primary)
    return spec.primary, other


def _ordinal_op(spec: ChainSpec, o: Ordinal) -> Operation:
    if o.from_side in ROAD_SIDES and o.along is not None:  # from the end / a corner of that road
        return _op(OpMethod.SELECT_ORDINAL, position=o.position, from_side=o.from_side, along=o.along[:200])
    if o.from_landmark is None:
        return _op(OpMethod.SELECT_ORDINAL, o.position, o.from_side, o.unit)
    kw: dict[str, Any] = {"position": o.position, "from_landmark": o.from_landmark[:200]}
    line = spec.role(spec.primary)
    if o.along is not None and o.along != o.from_landmark:
        kw["along"] = o.along[:200]
    elif spec.primary and spec.primary != o.from_landmark and line is not None and line.has(Role.ON):
        kw["along"] = spec.primary[:200]
    if o.travel_side in ("left", "right") and "along" in kw:
        kw["travel_side"] = o.travel_side
    return _op(OpMethod.SELECT_ORDINAL, **kw)


def _final(spec: ChainSpec) -> Operation:
    """Nearest to the corner the text names (when nothing was counted from it), else to the anchor."""
    if not spec.primary:
        return _op(OpMethod.NEAREST_TO, "uav")
    counted_from = spec.ordinal.from_landmark if spec.ordinal is not None else None
    primary = spec.role(spec.primary)
    pair = between_pair(spec)
    if pair is not None:
        return _op(OpMethod.NEAREST_TO, pair[0][:200], other=pair[1][:200])
    corners = [r.name for r in spec.roles if r.name not in (spec.primary, counted_from) and r.has(Role.CORNER)]
    if primary is not None and (primary.has(Role.CORNER) or primary.has(Role.ON)) and corners:
        return _op(OpMethod.NEAREST_TO, spec.primary[:200], other=corners[0][:200])
    if len(corners) >= 2 and counted_from is None:
        # "next to the shop, on the corner of A and B": the candidates are the anchor's, the corner picks
        return _op(OpMethod.NEAREST_TO, corners[0][:200], other=corners[1][:200])
    return _op(OpMethod.NEAREST_TO, spec.primary[:200])


def _neighbour_ops(
    neighbours: Sequence[tuple[Relation, ObjectClass, Color | None]], target_vehicle: bool = False
) -> list[Operation]:
    between = [(c, col) for rel, c, col in neighbours if rel is Relation.BETWEEN and c in _NEIGHBOUR_CLASSES]
    if len(between) >= 1:
        (c1, col1), (c2, col2) = between[0], between[1] if len(between) > 1 else between[0]
        kw: dict[str, Any] = {
            "relation": FilterRelation.BETWEEN.value,
            "object_class": c1.value,
            "other_class": c2.value,
        }
        if col1 is not None:
            kw["color"] = col1.value
        if col2 is not None:
            kw["other_color"] = col2.value
        return [_op(OpMethod.FILTER_BY_RELATION, **kw)]
    usable = [
        (rel, cls, col) for rel, cls, col in neighbours if rel in NEIGHBOUR_RELATIONS and cls in _NEIGHBOUR_CLASSES
    ]
    # A coloured neighbour pins the target down better than "near a building"; one building and one
    # vehicle neighbour each ("in front of the grey house, a red car parked next to it"): two kinds of
    # evidence, where two of one kind would mostly repeat it.
    usable.sort(key=lambda n: n[2] is None)
    out: list[Operation] = []
    for vehicle in (False, True):
        for rel, cls, col in usable:
            if (cls in VEHICLE_CLASSES) is vehicle:
                kw = {"relation": _neighbour_relation(rel, cls, target_vehicle).value, "object_class": cls.value}
                if col is not None:
                    kw["color"] = col.value
                out.append(_op(OpMethod.FILTER_BY_RELATION, **kw))
                break
    return out


def _neighbour_relation(rel: Relation, cls: ObjectClass, vehicle: bool) -> FilterRelation:
    """A vehicle in front of a building stands between it and the road its facade faces. Only a
    vehicle's: a building's description says what is in front of *it* ("two trees in front of this
    building"), and a vehicle's front is its heading, which an outline does not give: both stay near."""
    if rel is Relation.IN_FRONT_OF and cls is ObjectClass.BUILDING and vehicle:
        return FilterRelation.IN_FRONT_OF
    return NEIGHBOUR_RELATIONS[rel]


def _has_ops(spec: ChainSpec) -> list[Operation]:
    """ "with a white car in the driveway": the car belongs to the target (is nearest to it)."""
    out = []
    for cls, col in spec.has[:1]:
        kw: dict[str, Any] = {
            "relation": FilterRelation.WITH.value,
            "object_class": "vehicle" if cls in VEHICLE_CLASSES else cls.value,
        }
        if col is not None:
            kw["color"] = col.value
        out.append(_op(OpMethod.FILTER_BY_RELATION, **kw))
    return out


def validate(ops: Sequence[Operation]) -> list[Operation]:
    """Round-trip through the memory service's own checks (raises ChainError naming the step)."""
    chain = parse_chain([op.model_dump(mode="json") for op in ops])
    bind_chain(chain)
    return chain
