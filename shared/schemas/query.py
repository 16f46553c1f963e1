"""The scene-graph query language: an operation chain over an allow-list of methods.

A chain is ``[{"method": ..., "args": [...], "kwargs": {...}}, ...]`` as in the paper's appendix.
Each method has a parameter model below; :func:`bind_chain` checks the method name against the
allow-list and binds positional and keyword arguments to that model, so an unknown method or a bad
argument is a validation error naming the step — never a ``getattr`` on an arbitrary name.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from shared.schemas.base import Message, Point
from shared.schemas.vocab import Color, EdgeRelation, ObjectClass

Scalar = Annotated[str, Field(max_length=200)] | int | float | bool | None
ArgValue = Scalar | Annotated[list[Scalar], Field(max_length=16)]
MAX_CHAIN_LENGTH = 16


class OpMethod(StrEnum):
    GET_GEONODE_BY_NAME = "get_geonode_by_name"
    GET_CHILD_NODES = "get_child_nodes"
    FILTER_BY_CLASS = "filter_by_class"
    FILTER_BY_ATTRIBUTE = "filter_by_attribute"
    FILTER_BY_RELATION = "filter_by_relation"
    SELECT_ORDINAL = "select_ordinal"
    NEAREST_TO = "nearest_to"


class Operation(Message):
    """One step of a chain as it travels (unbound)."""

    schema_name = "operation"

    method: OpMethod
    args: Annotated[list[ArgValue], Field(max_length=8)] = Field(default_factory=list)
    kwargs: Annotated[dict[Annotated[str, Field(max_length=64)], ArgValue], Field(max_length=8)] = Field(
        default_factory=dict
    )


OpChain = Annotated[list[Operation], Field(min_length=1, max_length=MAX_CHAIN_LENGTH)]

#: Class names the query accepts besides :class:`ObjectClass` values ("vehicle" = car or van).
CLASS_ALIASES: dict[str, tuple[ObjectClass, ...]] = {
    "vehicle": (ObjectClass.CAR, ObjectClass.VAN_TRUCK),
    "van": (ObjectClass.VAN_TRUCK,),
    "truck": (ObjectClass.VAN_TRUCK,),
    "parking": (ObjectClass.PARKING_LOT,),
    "green_space": (ObjectClass.GROUND,),
    "tree": (ObjectClass.TREE_VEGETATION,),
}


def resolve_class(name: str) -> tuple[ObjectClass, ...]:
    """Query class name → the object classes it stands for (raises ValueError if unknown)."""
    key = name.strip().lower().replace(" ", "_")
    if key in CLASS_ALIASES:
        return CLASS_ALIASES[key]
    try:
        return (ObjectClass(key),)
    except ValueError:
        raise ValueError(f"unknown object class {name!r}") from None


class OpParams(BaseModel):
    """Base of the per-method parameter models."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _class_name(v: str) -> str:
    resolve_class(v)
    return v.strip().lower().replace(" ", "_")


#: Unambiguous spellings of edge relations a chain generator may use ("next to" → adjacent_to).
RELATION_ALIASES: dict[str, EdgeRelation] = {
    "next_to": EdgeRelation.ADJACENT_TO,
    "beside": EdgeRelation.ADJACENT_TO,
    "adjacent": EdgeRelation.ADJACENT_TO,
    "in": EdgeRelation.CONTAINS,
    "inside": EdgeRelation.CONTAINS,
    "within": EdgeRelation.CONTAINS,
    "corner": EdgeRelation.NEAR_CORNER,
    "at_corner": EdgeRelation.NEAR_CORNER,
    "north": EdgeRelation.NORTH_OF,
    "northeast": EdgeRelation.NORTHEAST_OF,
    "east": EdgeRelation.EAST_OF,
    "southeast": EdgeRelation.SOUTHEAST_OF,
    "south": EdgeRelation.SOUTH_OF,
    "southwest": EdgeRelation.SOUTHWEST_OF,
    "west": EdgeRelation.WEST_OF,
    "northwest": EdgeRelation.NORTHWEST_OF,
}


def _relation(item: Any) -> EdgeRelation:
    key = str(item).strip().lower().replace(" ", "_").replace("-", "_")
    if key in RELATION_ALIASES:
        return RELATION_ALIASES[key]
    try:
        return EdgeRelation(key)
    except ValueError:
        allowed = ", ".join(r.value for r in EdgeRelation)
        raise ValueError(f"unknown relation {item!r} (allowed: {allowed})") from None


def _relations(v: Any) -> tuple[EdgeRelation, ...]:
    if isinstance(v, str):
        v = [p for p in (s.strip() for s in v.split(",")) if p]
    if not isinstance(v, list | tuple) or not v:
        raise ValueError("relation_type must be a relation name or a non-empty list of them")
    out: list[EdgeRelation] = []
    for item in v:
        rel = _relation(item)
        if rel not in out:
            out.append(rel)
    return tuple(out)


#: Colour words a chain generator may use besides :class:`Color` values.
COLOR_SYNONYMS: dict[str, Color] = {
    "grey": Color.GRAY,
    "dark_gray": Color.GRAY,
    "dark_grey": Color.GRAY,
    "light_gray": Color.SILVER,
    "light_grey": Color.SILVER,
    "maroon": Color.DARK_RED,
    "burgundy": Color.DARK_RED,
    "crimson": Color.RED,
    "navy": Color.DARK_BLUE,
    "navy_blue": Color.DARK_BLUE,
    "sky_blue": Color.LIGHT_BLUE,
    "cyan": Color.LIGHT_BLUE,
    "tan": Color.BEIGE,
    "cream": Color.BEIGE,
    "violet": Color.PURPLE,
    "golden": Color.GOLD,
}


def normalize_color(name: str) -> Color:
    """A colour word (``"Grey"``, ``"dark red"``, ``"navy"``) → :class:`Color` (ValueError if unknown)."""
    key = name.strip().lower().replace(" ", "_").replace("-", "_")
    if key in COLOR_SYNONYMS:
        return COLOR_SYNONYMS[key]
    try:
        return Color(key)
    except ValueError:
        raise ValueError(f"unknown colour {name!r}") from None


def _color(v: Any) -> Any:
    return normalize_color(v) if isinstance(v, str) else v


class GetGeonodeByName(OpParams):
    """Landmark nodes whose name matches (typo- and case-tolerant)."""

    name: Annotated[str, Field(min_length=1, max_length=200)]


class GetChildNodes(OpParams):
    """Nodes related to the current nodes by one of the relations (edge source → target).

    ``include_self`` keeps the current nodes too ("X's parking lot" is X itself when X is a lot).
    """

    relation_type: tuple[EdgeRelation, ...] = (EdgeRelation.CONTAINS,)
    include_self: bool = False

    @field_validator("relation_type", mode="before")
    @classmethod
    def _rel(cls, v: Any) -> tuple[EdgeRelation, ...]:
        return _relations(v)


class FilterByClass(OpParams):
    object_class: str

    @field_validator("object_class")
    @classmethod
    def _cls(cls, v: str) -> str:
        return _class_name(v)


class FilterByAttribute(OpParams):
    """Keep nodes whose attribute matches; a ``color`` value is normalised to a :class:`Color` name."""

    key: Literal["color", "shape", "size", "roof", "kind"]
    value: Annotated[str, Field(min_length=1, max_length=64)]

    @model_validator(mode="after")
    def _colour_value(self) -> FilterByAttribute:
        if self.key == "color":
            object.__setattr__(self, "value", normalize_color(self.value).value)
        return self


class FilterRelation(StrEnum):
    """The relations of ``filter_by_relation`` (the one list the parser, memory and the trace read)."""

    ADJACENT_TO = "adjacent_to"
    BETWEEN = "between"
    SAME_ROW = "same_row"
    NORTH_OF = "north_of"
    NORTHEAST_OF = "northeast_of"
    EAST_OF = "east_of"
    SOUTHEAST_OF = "southeast_of"
    SOUTH_OF = "south_of"
    SOUTHWEST_OF = "southwest_of"
    WEST_OF = "west_of"
    NORTHWEST_OF = "northwest_of"
    ACROSS_FROM = "across_from"
    NEAR = "near"
    INSIDE = "inside"
    FRONTS = "fronts"
    IN_FRONT_OF = "in_front_of"
    BEHIND = "behind"
    WITH = "with"
    AT_END_OF = "at_end_of"  # at an end of a road: its dead end when it has one


#: The compass relations of ``filter_by_relation`` (on that side of a landmark, or of a neighbour).
DIRECTION_RELATIONS = frozenset(
    {
        FilterRelation.NORTH_OF,
        FilterRelation.NORTHEAST_OF,
        FilterRelation.EAST_OF,
        FilterRelation.SOUTHEAST_OF,
        FilterRelation.SOUTH_OF,
        FilterRelation.SOUTHWEST_OF,
        FilterRelation.WEST_OF,
        FilterRelation.NORTHWEST_OF,
    }
)
#: Relations of ``filter_by_relation`` that need a named landmark (``landmark=``) as the other side.
LANDMARK_ONLY_RELATIONS = frozenset({FilterRelation.FRONTS, FilterRelation.BEHIND, FilterRelation.AT_END_OF})
#: Relations to a named landmark or, without one, to an object of ``object_class`` ("in front of a house").
LANDMARK_OR_OBJECT_RELATIONS = frozenset({FilterRelation.IN_FRONT_OF, FilterRelation.INSIDE})
#: Relations that compare a node with other objects only (no ``landmark=``; ``between`` also takes two landmarks).
OBJECT_ONLY_RELATIONS = frozenset({FilterRelation.BETWEEN, FilterRelation.SAME_ROW, FilterRelation.WITH})


class FilterByRelation(OpParams):
    """Keep nodes that have ``relation`` to another node of the given class/colour.

    ``between`` needs two distinct neighbours: the first described by object_class/color, the
    second by other_class/other_color (defaulting to the first's).

    With ``landmark`` the other side is that named landmark instead (class/colour ignored):
    ``inside`` (in it, e.g. on a road), ``fronts`` (in its front row: a house on a road, a car in
    the driveway of one), ``in_front_of``/``behind`` (beyond its front or back; the front faces the
    road it fronts; ``in_front_of`` without a landmark: between an object of ``object_class`` and
    the road that object faces), a direction (``north_of``: on that side of it), ``adjacent_to``, ``near``,
    ``across_from`` (a road in between) and ``between`` (with ``other_landmark``: the node lies
    between the two named landmarks; with ``object_class`` instead: between the landmark and an
    object of that class and colour) and ``at_end_of`` (by an end of a road's centre line: its dead
    end when it has one, else either end). ``inside`` without a landmark means inside a node of
    ``object_class`` (a car in a parking lot); ``with`` keeps the nodes a matching object belongs
    to (the house whose driveway a car stands in). The memory service documents the geometry.
    """

    relation: FilterRelation
    object_class: str | None = None
    color: Color | None = None
    other_class: str | None = None
    other_color: Color | None = None
    landmark: Annotated[str, Field(min_length=1, max_length=200)] | None = None
    other_landmark: Annotated[str, Field(min_length=1, max_length=200)] | None = None

    @field_validator("object_class", "other_class")
    @classmethod
    def _cls(cls, v: str | None) -> str | None:
        return None if v is None else _class_name(v)

    @field_validator("color", "other_color", mode="before")
    @classmethod
    def _col(cls, v: Any) -> Any:
        return _color(v)

    @model_validator(mode="after")
    def _other_side(self) -> FilterByRelation:
        pair = self.relation is FilterRelation.BETWEEN and self.landmark is not None
        if self.other_landmark is not None and not pair:
            raise ValueError("other_landmark is the second landmark of 'between': it needs 'between' and a landmark")
        if pair and self.other_landmark is None and self.object_class is None:
            raise ValueError(
                "relation 'between' with a landmark needs other_landmark or object_class (the second of the pair)"
            )
        if pair and self.other_landmark == self.landmark:
            raise ValueError("'between' needs two different landmarks")
        if self.landmark is not None and self.relation in OBJECT_ONLY_RELATIONS and not pair:
            raise ValueError(f"relation {self.relation.value!r} compares objects: it takes no landmark")
        if self.landmark is None and self.relation in LANDMARK_ONLY_RELATIONS:
            raise ValueError(f"relation {self.relation.value!r} needs a landmark")
        if self.relation in LANDMARK_OR_OBJECT_RELATIONS and self.landmark is None and self.object_class is None:
            raise ValueError(f"relation {self.relation.value!r} needs a landmark or an object_class")
        return self


#: A side to count from; ``map_edge`` is the edge of the map nearest the candidates ("the second
#: house from the edge of the map"); ``end`` and ``corner`` are places on the road ``along`` names
#: (its dead end, where it meets another road), counted from along its centre line.
Side = Literal["left", "right", "north", "south", "east", "west", "top", "bottom", "map_edge", "end", "corner"]
#: The sides of :data:`Side` that are places on a road: they need ``along``.
ROAD_SIDES = frozenset({"end", "corner"})


class SelectOrdinal(OpParams):
    """Pick by order: the ``position``-th object (1-based, or first/middle/last) counted from a side.

    ``unit="row"`` groups the candidates into rows first (lines of parked vehicles, told apart
    across their headings) and keeps the chosen row. ``left``/``right`` are as seen from the
    ``viewer`` landmark (looking at the candidates); without a viewer they mean west/east.
    ``map_edge`` counts inwards from the edge of the map nearest the candidates.

    ``from_landmark`` counts by distance from that landmark instead, nearest first, separately on
    each side of it ("the 6th house from the corner with X"); ``along`` names the line the
    candidates stand along (the road they front), whose two sides are counted apart too.
    ``from_side`` is then ignored.

    ``travel_side`` (with ``from_landmark`` and ``along``) is an egocentric hand: "the second house
    on the left if you come from X" keeps only the count on that hand of a traveller who enters
    ``along`` at its junction with ``from_landmark`` and drives along it away from that junction.

    ``from_side="end"`` / ``"corner"`` (with ``along``, without ``from_landmark``) count along that
    road's centre line from its end (its dead end when it has one: "the last house on X", "the 2nd
    from the end of X") or from where it meets another road ("the first building at the corner of
    X"), on each side of the road apart, for a text that names no road the count starts from.
    """

    position: int | Literal["first", "middle", "last"]
    from_side: Side = "left"
    unit: Literal["object", "row"] = "object"
    viewer: Annotated[str, Field(max_length=200)] | None = None
    from_landmark: Annotated[str, Field(min_length=1, max_length=200)] | None = None
    along: Annotated[str, Field(min_length=1, max_length=200)] | None = None
    travel_side: Literal["left", "right"] | None = None

    @field_validator("position")
    @classmethod
    def _pos(cls, v: int | str) -> int | str:
        if isinstance(v, int) and not 1 <= v <= 50:
            raise ValueError("position must be between 1 and 50")
        return v

    @model_validator(mode="after")
    def _counting(self) -> SelectOrdinal:
        on_road = self.from_side in ROAD_SIDES
        if on_road and (self.along is None or self.from_landmark is not None or self.unit == "row"):
            raise ValueError(
                f"from_side {self.from_side!r} is a place on the road along names: it needs along, "
                "and counts objects, not rows, with no from_landmark"
            )
        if self.along is not None and self.from_landmark is None and not on_road:
            raise ValueError("along needs from_landmark or from_side 'end'/'corner' (the road the count runs along)")
        if self.from_landmark is not None and self.unit == "row":
            raise ValueError("rows are counted from a side, not from a landmark")
        if self.travel_side is not None and (self.along is None or self.from_landmark is None):
            raise ValueError("travel_side needs along and from_landmark (the road travelled and where from)")
        return self


class NearestTo(OpParams):
    """Keep the candidate nearest to a named landmark (or the UAV with ``"uav"``).

    With ``other``, nearest to where the two named landmarks meet (a junction of two roads; the
    gap between them when they do not touch): "near the corner with X".
    """

    name: Annotated[str, Field(min_length=1, max_length=200)]
    other: Annotated[str, Field(min_length=1, max_length=200)] | None = None


PARAMS: dict[OpMethod, type[OpParams]] = {
    OpMethod.GET_GEONODE_BY_NAME: GetGeonodeByName,
    OpMethod.GET_CHILD_NODES: GetChildNodes,
    OpMethod.FILTER_BY_CLASS: FilterByClass,
    OpMethod.FILTER_BY_ATTRIBUTE: FilterByAttribute,
    OpMethod.FILTER_BY_RELATION: FilterByRelation,
    OpMethod.SELECT_ORDINAL: SelectOrdinal,
    OpMethod.NEAREST_TO: NearestTo,
}


class ChainError(ValueError):
    """A chain that does not bind; ``step`` is the 0-based index of the bad operation."""

    def __init__(self, step: int, message: str) -> None:
        super().__init__(f"step {step}: {message}")
        self.step = step
        self.reason = message


class BoundOp(BaseModel):
    model_config = ConfigDict(frozen=True)
    method: OpMethod
    params: OpParams


def bind_operation(op: Operation, index: int = 0) -> BoundOp:
    """Bind one operation's args/kwargs to its parameter model."""
    model = PARAMS[op.method]
    names = list(model.model_fields)
    if len(op.args) > len(names):
        raise ChainError(index, f"{op.method.value} takes at most {len(names)} arguments, got {len(op.args)}")
    values: dict[str, Any] = dict(zip(names, op.args, strict=False))
    for k, v in op.kwargs.items():
        if k not in model.model_fields:
            raise ChainError(index, f"{op.method.value} has no argument {k!r} (has: {', '.join(names)})")
        if k in values:
            raise ChainError(index, f"{op.method.value} got argument {k!r} twice")
        values[k] = v
    try:
        return BoundOp(method=op.method, params=model(**values))
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        prefix = f"{op.method.value}: {where}" if where else op.method.value
        raise ChainError(index, f"{prefix}: {first['msg']}") from None


def parse_chain(raw: Any) -> list[Operation]:
    """Validate raw JSON (a list of operation dicts) into operations; errors name the step."""
    if not isinstance(raw, list):
        raise ChainError(0, "an operation chain must be a JSON array")
    if not 1 <= len(raw) <= MAX_CHAIN_LENGTH:
        raise ChainError(0, f"an operation chain needs 1..{MAX_CHAIN_LENGTH} steps, got {len(raw)}")
    ops = []
    for i, item in enumerate(raw):
        if not isinstance(item, dict):
            raise ChainError(i, "each step must be an object with method/args/kwargs")
        method = item.get("method")
        if not isinstance(method, str) or method not in OpMethod._value2member_map_:
            allowed = ", ".join(m.value for m in OpMethod)
            raise ChainError(i, f"unknown method {str(method)[:60]!r} (allowed: {allowed})")
        try:
            ops.append(Operation.model_validate(item))
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"])
            raise ChainError(i, f"{where}: {first['msg']}") from None
    return ops


def bind_chain(ops: list[Operation]) -> list[BoundOp]:
    return [bind_operation(op, i) for i, op in enumerate(ops)]


class QueryRequest(Message):
    """``POST /v1/episodes/{id}/query`` on the memory service."""

    schema_name = "query_request"

    chain: OpChain
    relax: bool = True
    max_trials: Annotated[int, Field(ge=0, le=10)] = 4
    uav_position: Point | None = None


class TraceStep(Message):
    schema_name = "trace_step"

    method: OpMethod
    detail: Annotated[str, Field(max_length=500)] = ""
    count: int
    fallback: bool = False
    note: Annotated[str, Field(max_length=500)] = ""
    #: this step's likelihood (0..1] for the answer and the runner-up, by node id (scored queries)
    evidence: Annotated[dict[Annotated[str, Field(max_length=64)], float], Field(max_length=4)] = Field(
        default_factory=dict
    )


class QueryResult(Message):
    """What a chain found: the chosen node, the candidates, and a trace like the paper's."""

    schema_name = "query_result"

    found: bool
    node_id: str | None = None
    node_layer: str | None = None
    node_class: str | None = None
    position: Point | None = None
    candidates: list[str] = Field(default_factory=list)
    relaxed: bool = False
    trials: int = 0
    confidence: float = 0.0  # the chosen node's detection confidence
    #: how sure the query is of its answer, in [0, 1]: how well it fits the chain (the product of
    #: the steps' evidence) times its margin over the runner-up (0 for a tie); 0 when not found
    match_confidence: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    match_score: float = 0.0  # the answer's log score (the sum of the steps' log evidence)
    runner_up: str | None = None
    trace: list[TraceStep] = Field(default_factory=list)
    trace_text: str = ""
