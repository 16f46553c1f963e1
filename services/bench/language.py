"""``geonav bench language``: how much of what real describers say reaches the operation chain.

The ruler for the parser and op-chain generation on the 256 real CityNav descriptions of
``../shared/realdata`` (read in place; the repository holds only hand labels keyed by episode id,
``tests/fixtures/realdata_relation_labels.json``, schema :class:`LabelSet`). Every text is parsed
with the reasoner's offline parser, the map's landmark names as candidates, and its op chain is
read back into the relations it expresses (:func:`expressed`, the one place that maps chain
operations to relation kinds, table :data:`OP_KINDS`). A labelled relation is

- **carried** when the chain expresses its kind *with the right anchor* (the labelled landmark;
  for an ordinal the landmark counted from, else the line counted along; a relation to an unnamed
  thing, anchor null, needs the kind only);
- **present** when the chain expresses its kind with any anchor (what a kind-only count sees).

Besides the relations: target class (strict, and "vehicle"-tolerant as in
:mod:`services.reasoner.evaluation`), the target's own colours and its roof colours (each an exact
set), landmark recall, spurious landmarks and the exact landmark set.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.reasoner.parsing import InstructionParser, KnownLandmark, ParseDetail
from services.reasoner.policies.localize import chain_text
from shared.schemas.query import Operation, OpMethod
from shared.schemas.vocab import DIRECTION_RELATIONS, VEHICLE_CLASSES, Color, EdgeRelation, ObjectClass

REPO = Path(__file__).resolve().parents[2]
REAL_TEXTS = REPO.parent / "shared" / "realdata" / "citynav_val_unseen_birmingham_block_5_instructions.jsonl"
LABELS = REPO / "tests" / "fixtures" / "realdata_relation_labels.json"


# --- the label schema ----------------------------------------------------------------------------


class RelationKind(StrEnum):
    """What a description says about where the target is (one relation of the target).

    Only relations *of the target* are labelled: a reference object's own description ("the house
    that faces Alexander Gardens") is folded into the relation that uses it (``from`` of an
    ordinal). ``anchor`` is a landmark of :attr:`LabelSet.landmark_names` or null when the relatum
    is unnamed (then ``ref`` says what it is: "track", "car:red car:white", "map edge").
    """

    #: On, along or off a named road: a building on/along/fronting it, a vehicle on it or parked
    #: along it ("on Walsall Road", "along Teddington Grove", "in the curve of …"). anchor: the road.
    ON_ROAD = "on_road"
    #: On a named side of a road ("the left side of Teddington Grove", "south side of Walsall Road",
    #: "above Walsall Road"). anchor: the road; side; frame.
    SIDE_OF_ROAD = "side_of_road"
    #: On a compass / map / traveller side of a landmark or object ("to the left of the NCF
    #: Distribution building", "north of …", "below …"). anchor or ref; side; frame.
    SIDE_OF = "side_of"
    #: Next to, beside, by, adjacent to, attached/connected to, "on the side of", "parked against".
    NEXT_TO = "next_to"
    #: Near, close to, nearby, "at" a place (looser than next_to).
    NEAR = "near"
    #: Across (the street / road) from, opposite, "across is X".
    ACROSS_FROM = "across_from"
    #: In front of a landmark or a non-house object (a vehicle on the street in front of a house too).
    IN_FRONT_OF = "in_front_of"
    #: Behind, at the back of, "in the back", "behind the back yards of the houses on X".
    BEHIND = "behind"
    #: Between two things: anchor / other when named, ref for the unnamed ones ("between a red car
    #: and a white car", "a black car on both sides").
    BETWEEN = "between"
    #: At a corner: of two roads (anchor, other), of one named road, or of an unnamed thing (ref:
    #: "corner of the lot"). The corner *of the map* is :attr:`EDGE_OF_MAP`.
    CORNER = "corner"
    #: A vehicle in a parking lot / parking area / car park (anchor: whose lot, or null).
    IN_LOT = "in_lot"
    #: A vehicle in a house's driveway, drive, front yard or lawn, or "parked in front of a house".
    IN_DRIVEWAY = "in_driveway"
    #: A building with vehicles in its driveway / in front of it ("has a red car in front of it").
    #: ref: the vehicles.
    WITH_VEHICLE = "with_vehicle"
    #: A vehicle with another vehicle next to / behind / in front of it. ref: the other vehicles.
    NEAR_VEHICLE = "near_vehicle"
    #: A counted position: "the second building on the left if you come from X", "3 houses to the
    #: right of …", "bottom-most", "second to last", "first from the right", "the middle of the row".
    #: index (1-based, or "middle"); side: the end counted from ("end" = the far end / last);
    #: from: the landmark counted from; anchor: the road or set counted along (null for a row of a
    #: lot); frame when a side is given.
    ORDINAL = "ordinal"
    #: At the end, top, tip of a road ("at the end of Teddington Grove", "easternmost tip").
    END_OF = "end_of"
    #: At, near or cut off by the edge or corner of the map / scene.
    EDGE_OF_MAP = "edge_of_map"
    #: The target faces a landmark ("facing the One-Stop building").
    FACING = "facing"


Frame = Literal["allocentric", "egocentric"]
Side = Literal[
    "left",
    "right",
    "top",
    "bottom",
    "north",
    "south",
    "east",
    "west",
    "northeast",
    "northwest",
    "southeast",
    "southwest",
    "end",
]
_SIDED = frozenset({RelationKind.SIDE_OF, RelationKind.SIDE_OF_ROAD})


class RelationLabel(BaseModel):
    """One relation of the target.

    ``frame``: *allocentric* when the side is fixed to the map (a compass word, or top/bottom/left/
    right of the north-up map as seen from above); *egocentric* when it is relative to a traveller
    or viewer the text sets up ("on your left if you come from X", "heading down …", "if you're
    facing X from the track"). Null when no side is given.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    kind: RelationKind
    anchor: str | None = None
    other: str | None = None  # the second named landmark of a corner / between
    ref: str | None = None  # what an unnamed relatum is
    side: Side | None = None
    index: int | Literal["middle"] | None = Field(default=None)
    from_: str | None = Field(default=None, alias="from")
    frame: Frame | None = None

    @model_validator(mode="after")
    def _fields_of_kind(self) -> RelationLabel:
        if self.kind is RelationKind.ORDINAL and self.index is None:
            raise ValueError("an ordinal needs its index")
        if isinstance(self.index, int) and not 1 <= self.index <= 50:
            raise ValueError("index must be between 1 and 50")
        if self.kind in _SIDED and self.side is None:
            raise ValueError(f"{self.kind.value} needs a side")
        if self.kind is RelationKind.SIDE_OF_ROAD and self.anchor is None:
            raise ValueError("side_of_road needs the road as anchor")
        if self.side is not None and self.side != "end" and self.frame is None:
            raise ValueError("a side needs its frame (allocentric or egocentric)")
        return self

    @property
    def names(self) -> list[str]:
        return [n for n in (self.anchor, self.other, self.from_) if n]

    def wanted_anchor(self) -> str | None:
        """The landmark a chain must tie this relation to (ordinal: counted from, else along)."""
        if self.kind is RelationKind.ORDINAL:
            return self.from_ or self.anchor
        return self.anchor


class TextLabel(BaseModel):
    """The hand label of one description: what it asks for and where it says it is."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    target_class: ObjectClass
    colors: list[Color] = Field(default_factory=list)  # the target's own (wall, body) colours
    roof_colors: list[Color] = Field(default_factory=list)
    landmarks: list[str] = Field(default_factory=list)  # named places mentioned, in order of mention
    relations: list[RelationLabel] = Field(default_factory=list)


class LabelSet(BaseModel):
    """The fixture: landmark names of the map (roads among them) and one label per episode id."""

    model_config = ConfigDict(extra="forbid")

    about: str
    landmark_names: list[str]
    roads: list[str]
    labels: dict[str, TextLabel]

    @model_validator(mode="after")
    def _names_known(self) -> LabelSet:
        known = set(self.landmark_names)
        if not set(self.roads) <= known:
            raise ValueError(f"roads not among the landmark names: {sorted(set(self.roads) - known)}")
        for key, lab in self.labels.items():
            if key.count(":") != 2:
                raise ValueError(f"{key}: ids are map:object_id:description_id")
            used = set(lab.landmarks).union(*(r.names for r in lab.relations))
            if not used <= known:
                raise ValueError(f"{key}: unknown landmark names {sorted(used - known)}")
            if not {n for r in lab.relations for n in r.names} <= set(lab.landmarks):
                raise ValueError(f"{key}: a relation names a landmark the text does not mention")
        return self

    def known(self) -> list[KnownLandmark]:
        roads = set(self.roads)
        return [KnownLandmark(n, n in roads) for n in self.landmark_names]


def load_labels(path: Path = LABELS) -> LabelSet:
    return LabelSet.model_validate_json(path.read_text(encoding="utf-8"))


def load_texts(path: Path = REAL_TEXTS) -> dict[str, str]:
    """Episode id (``map:object:description``) → the description, read in place."""
    out: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip():
            row = json.loads(line)
            out[":".join(str(p) for p in row["episode_id"])] = str(row["instruction"])
    return out


# --- what a chain expresses ------------------------------------------------------------------------

K = RelationKind
_DIRECTIONS = frozenset(r.value for r in DIRECTION_RELATIONS)
_VEHICLE_NAMES = frozenset({"vehicle", "van", "truck", *(c.value for c in VEHICLE_CLASSES)})

#: The mapping kind ↔ chain operations, the only place it is defined. Keys are what an operation
#: is; values the relation kinds it expresses. ``filter_by_relation(relation=R, landmark=A)``
#: expresses ``OP_KINDS["landmark:R"]`` about A; without a landmark, ``OP_KINDS["object:R"]`` (or
#: ``"object:R:vehicle"`` / ``"object:R:building"`` by the neighbour's class) about no anchor.
#: ``get_child_nodes`` from the landmark A the chain just fetched expresses ``"children:…"`` about A
#: by its relation types; after ``filter_by_class('parking_lot')`` its ``contains`` step is "the
#: cars in A's lot" (``"lot_children"``). ``select_ordinal`` expresses ordinal (and end_of when it
#: picks the first or last) about its ``from_landmark``, its ``along``, its ``viewer`` and the chain's
#: anchor; ``nearest_to(A, other=B)`` a corner of A and B. A compass side of a *road*
#: (``filter_by_relation(relation='south_of', landmark=<road>)``, or one side of its children) is
#: ``side_of_road``: memory reads the side of a line-like landmark from its nearest outline point, i.e.
#: which side of the carriageway; so is a count kept on the traveller's hand along a road
#: (``select_ordinal(travel_side=…, along=<road>)``); a count from ``map_edge`` is at the map's
#: edge (``edge_of_map``).
OP_KINDS: dict[str, frozenset[RelationKind]] = {
    "landmark:inside": frozenset({K.ON_ROAD, K.IN_LOT}),
    "landmark:fronts": frozenset({K.ON_ROAD, K.FACING}),
    "landmark:in_front_of": frozenset({K.IN_FRONT_OF}),
    "landmark:behind": frozenset({K.BEHIND}),
    "landmark:across_from": frozenset({K.ACROSS_FROM}),
    "landmark:between": frozenset({K.BETWEEN}),  # about landmark and other_landmark
    "landmark:at_end_of": frozenset({K.END_OF}),
    "landmark:adjacent_to": frozenset({K.NEXT_TO, K.NEAR}),
    "landmark:near": frozenset({K.NEAR}),
    "landmark:direction": frozenset({K.SIDE_OF}),
    "object:between": frozenset({K.BETWEEN}),
    "object:with": frozenset({K.WITH_VEHICLE}),
    "object:inside": frozenset({K.IN_LOT}),
    "object:across_from": frozenset({K.ACROSS_FROM}),
    "object:direction": frozenset({K.SIDE_OF}),
    "object:adjacent_to:building": frozenset({K.IN_DRIVEWAY, K.NEXT_TO}),
    "object:adjacent_to:vehicle": frozenset({K.NEAR_VEHICLE, K.NEXT_TO}),
    "object:near:building": frozenset({K.NEAR}),
    "object:near:vehicle": frozenset({K.NEAR_VEHICLE, K.NEAR}),
    "object:same_row": frozenset({K.NEAR_VEHICLE}),
    "children:across_from": frozenset({K.ACROSS_FROM}),  # relation types include across_from
    "children:on": frozenset({K.ON_ROAD, K.NEXT_TO, K.NEAR}),  # only contains / adjacent_to
    "children:corner": frozenset({K.CORNER, K.NEAR}),  # near_corner first
    "children:direction": frozenset({K.SIDE_OF, K.NEAR}),  # one compass side (± adjacent_to)
    "children:near": frozenset({K.NEAR}),  # anything else around the landmark
    "lot_children": frozenset({K.IN_LOT}),
    "select_ordinal": frozenset({K.ORDINAL}),
    "select_ordinal:end": frozenset({K.ORDINAL, K.END_OF}),
    "nearest_to:other": frozenset({K.CORNER}),
}


@dataclass(frozen=True, slots=True)
class Expressed:
    """A relation kind a chain expresses, and the landmark it ties it to (None: no landmark)."""

    kind: RelationKind
    anchor: str | None


def _kw(op: Operation, key: str) -> Any:
    return op.kwargs.get(key)


def _arg(op: Operation) -> str | None:
    return str(op.args[0]) if op.args else None


def _children_key(rels: Sequence[str]) -> str:
    found = set(rels)
    if EdgeRelation.ACROSS_FROM.value in found:
        return "children:across_from"
    if found <= {EdgeRelation.CONTAINS.value, EdgeRelation.ADJACENT_TO.value}:
        return "children:on"
    if rels and rels[0] == EdgeRelation.NEAR_CORNER.value:
        return "children:corner"
    dirs = found & _DIRECTIONS
    if dirs and len(dirs) <= 3 and found - dirs <= {EdgeRelation.ADJACENT_TO.value}:
        return "children:direction"
    return "children:near"


def _filter_key(op: Operation) -> str:
    rel = str(_kw(op, "relation"))
    rel_key = "direction" if rel in _DIRECTIONS else rel
    if _kw(op, "landmark"):
        return f"landmark:{rel_key}"
    if rel in ("adjacent_to", "near"):
        cls = str(_kw(op, "object_class") or "")
        return f"object:{rel}:{'vehicle' if cls in _VEHICLE_NAMES else 'building'}"
    return f"object:{rel_key}"


def _ordinal_facts(op: Operation, primary: str | None, lines: Iterable[str] = ()) -> set[Expressed]:
    """A count is about its origin, its line, its viewer, the chain's anchor and ``lines``: the
    landmarks the candidates were kept for fronting or standing in (the count runs along them)."""
    pos = _kw(op, "position") if "position" in op.kwargs else (op.args[0] if op.args else None)
    kinds = OP_KINDS["select_ordinal:end" if pos in (1, "first", "last") else "select_ordinal"]
    anchors = {_kw(op, "from_landmark"), _kw(op, "along"), _kw(op, "viewer"), primary, None, *lines}
    out = {Expressed(k, a if a is None else str(a)) for k in kinds for a in anchors}
    if _kw(op, "travel_side") and _kw(op, "along"):
        out.add(Expressed(K.SIDE_OF_ROAD, str(_kw(op, "along"))))
    side = _kw(op, "from_side") if "from_side" in op.kwargs else (op.args[1] if len(op.args) > 1 else None)
    if side == "map_edge":
        out.add(Expressed(K.EDGE_OF_MAP, None))  # counted in from the map's edge: at it
    return out


#: Operation keys that, about a road, say which side of it the target is on.
_ROAD_SIDE_KEYS = frozenset({"landmark:direction", "children:direction"})


def expressed(chain: Sequence[Operation], roads: Iterable[str] = ()) -> set[Expressed]:
    """Every (relation kind, anchor) the chain expresses, by :data:`OP_KINDS` (``roads``: the
    landmark names that are roads, for ``side_of_road``)."""
    road_names = {r.casefold() for r in roads}
    lines: list[str] = []  # landmarks the candidates front or stand in, so far
    out: set[Expressed] = set()
    primary: str | None = None
    current: str | None = None  # the landmark the next get_child_nodes starts from
    lot = False
    for op in chain:
        m = op.method
        if m is OpMethod.GET_GEONODE_BY_NAME:
            current = _arg(op)
            primary = primary or current
            continue
        key: str | None = None
        anchor: str | None = None
        if m is OpMethod.GET_CHILD_NODES and current is not None:
            rels = [str(r) for r in (_kw(op, "relation_type") or ["contains"])]
            key = "lot_children" if lot and EdgeRelation.CONTAINS.value in rels else _children_key(rels)
            anchor = current
        elif m is OpMethod.FILTER_BY_CLASS:
            lot = _arg(op) == ObjectClass.PARKING_LOT.value
        elif m is OpMethod.FILTER_BY_RELATION:
            key = _filter_key(op)
            anchor = _kw(op, "landmark")
            if anchor and _kw(op, "relation") in ("fronts", "inside"):
                lines.append(str(anchor))
            if _kw(op, "other_landmark"):
                out.add(Expressed(K.BETWEEN, str(_kw(op, "other_landmark"))))
        elif m is OpMethod.SELECT_ORDINAL:
            out |= _ordinal_facts(op, primary, lines)
        elif m is OpMethod.NEAREST_TO and _kw(op, "other"):
            out |= {Expressed(K.CORNER, _arg(op)), Expressed(K.CORNER, str(_kw(op, "other")))}
        if key is not None:
            out |= {Expressed(k, anchor) for k in OP_KINDS.get(key, frozenset())}
            if key in _ROAD_SIDE_KEYS and anchor is not None and str(anchor).casefold() in road_names:
                out.add(Expressed(K.SIDE_OF_ROAD, anchor))
    return out


def _same(a: str | None, b: str | None) -> bool:
    return (a or "").casefold() == (b or "").casefold()


def carried(rel: RelationLabel, facts: Iterable[Expressed]) -> bool:
    """The chain expresses the relation's kind, tied to its landmark when it names one.

    A relation to an unnamed object (no anchor, a ``ref``) needs an operation about objects (one
    with no landmark): "near the track" is not carried by the children of some landmark.
    """
    want = rel.wanted_anchor()
    if want is None and rel.ref is not None:
        return any(f.kind is rel.kind and f.anchor is None for f in facts)
    return any(f.kind is rel.kind and (want is None or _same(f.anchor, want)) for f in facts)


def present(rel: RelationLabel, facts: Iterable[Expressed]) -> bool:
    """The chain expresses the relation's kind (any anchor)."""
    return any(f.kind is rel.kind for f in facts)


# --- scoring ---------------------------------------------------------------------------------------


@dataclass
class TextScore:
    """One description: the parse against its label (no text: it stays in ../shared/realdata)."""

    episode_id: str
    class_ok: bool
    class_vehicle_ok: bool
    colours_ok: bool
    roof_ok: bool
    landmarks_ok: bool
    landmark_tp: int
    landmark_fn: int
    landmark_fp: int
    relations: list[dict[str, Any]] = field(default_factory=list)  # kind, anchor, carried, present
    chain: str = ""

    def row(self) -> dict[str, Any]:
        return asdict(self)


def score_text(episode_id: str, label: TextLabel, detail: ParseDetail, roads: Iterable[str] = ()) -> TextScore:
    """Score one parse (with its op chain) against the hand label (``roads``: the map's road names)."""
    t = detail.parsed.target
    got_cls = t.object_class
    generic = t.attributes.get("kind") == "vehicle" and got_cls in VEHICLE_CLASSES
    facts = expressed(detail.op_chain, roads)
    got, want = set(detail.parsed.landmarks), set(label.landmarks)
    return TextScore(
        episode_id=episode_id,
        class_ok=got_cls is label.target_class,
        class_vehicle_ok=got_cls is label.target_class or (generic and label.target_class in VEHICLE_CLASSES),
        colours_ok=set(t.colors) == set(label.colors),
        roof_ok=set(detail.roof_colors) == set(label.roof_colors),
        landmarks_ok=got == want,
        landmark_tp=len(got & want),
        landmark_fn=len(want - got),
        landmark_fp=len(got - want),
        relations=[
            {
                "kind": r.kind.value,
                "anchor": r.wanted_anchor(),
                "carried": carried(r, facts),
                "present": present(r, facts),
            }
            for r in label.relations
        ],
        chain=chain_text(detail.op_chain),
    )


def _rate(k: int, n: int) -> float:
    return round(k / n, 4) if n else 0.0


def label_statistics(labels: LabelSet) -> dict[str, dict[str, int]]:
    """Per kind: how many texts carry it and how many relations of it there are."""
    texts: Counter[str] = Counter()
    rels: Counter[str] = Counter()
    for lab in labels.labels.values():
        kinds = [r.kind.value for r in lab.relations]
        rels.update(kinds)
        texts.update(set(kinds))
    return {k.value: {"texts": texts[k.value], "relations": rels[k.value]} for k in RelationKind if rels[k.value]}


def summarise(rows: Sequence[TextScore]) -> dict[str, Any]:
    """Per-kind carried / present rates, and the class, colour and landmark figures."""
    n = len(rows)
    by_kind: dict[str, list[dict[str, Any]]] = defaultdict(list)
    texts_by_kind: dict[str, set[str]] = defaultdict(set)
    for r in rows:
        for rel in r.relations:
            by_kind[rel["kind"]].append(rel)
            texts_by_kind[rel["kind"]].add(r.episode_id)
    kinds = {}
    for k in RelationKind:
        rels = by_kind.get(k.value, [])
        if rels:
            kinds[k.value] = {
                "texts": len(texts_by_kind[k.value]),
                "relations": len(rels),
                "carried": _rate(sum(x["carried"] for x in rels), len(rels)),
                "present": _rate(sum(x["present"] for x in rels), len(rels)),
            }
    all_rels = [x for r in rows for x in r.relations]
    tp, fn, fp = (sum(getattr(r, a) for r in rows) for a in ("landmark_tp", "landmark_fn", "landmark_fp"))
    return {
        "texts": n,
        "relations": len(all_rels),
        "carried": _rate(sum(x["carried"] for x in all_rels), len(all_rels)),
        "present": _rate(sum(x["present"] for x in all_rels), len(all_rels)),
        "texts_all_carried": _rate(sum(all(x["carried"] for x in r.relations) for r in rows), n),
        "target_class": _rate(sum(r.class_ok for r in rows), n),
        "target_class_vehicle_tolerant": _rate(sum(r.class_vehicle_ok for r in rows), n),
        "colours_exact": _rate(sum(r.colours_ok for r in rows), n),
        "roof_colours_exact": _rate(sum(r.roof_ok for r in rows), n),
        "landmark_recall": _rate(tp, tp + fn),
        "landmark_spurious": _rate(fp, tp + fp),
        "landmarks_exact": _rate(sum(r.landmarks_ok for r in rows), n),
        "by_kind": kinds,
    }


def _pct(v: float) -> str:
    return f"{100 * v:.1f}"


def markdown(summary: Mapping[str, Any]) -> str:
    s = summary
    lines = [
        f"Language on real CityNav descriptions: {s['texts']} texts, {s['relations']} labelled relations",
        "",
        "| relation kind | texts | relations | carried % | present % |",
        "|---|---:|---:|---:|---:|",
    ]
    for k, b in s["by_kind"].items():
        lines.append(f"| {k} | {b['texts']} | {b['relations']} | {_pct(b['carried'])} | {_pct(b['present'])} |")
    lines.append(
        f"| **all** | {s['texts']} | {s['relations']} | {_pct(s['carried'])} | {_pct(s['present'])} |",
    )
    lines += [
        "",
        "carried: the chain expresses the kind with the labelled anchor; present: the kind with any anchor.",
        f"Texts whose every relation is carried: {_pct(s['texts_all_carried'])} %.",
        "",
        "| target class % | (vehicle-tolerant) % | colours exact % | roof colours exact % | landmark recall % "
        "| spurious % | landmark set exact % |",
        "|---:|---:|---:|---:|---:|---:|---:|",
        f"| {_pct(s['target_class'])} | {_pct(s['target_class_vehicle_tolerant'])} | {_pct(s['colours_exact'])} "
        f"| {_pct(s['roof_colours_exact'])} | {_pct(s['landmark_recall'])} | {_pct(s['landmark_spurious'])} "
        f"| {_pct(s['landmarks_exact'])} |",
    ]
    return "\n".join(lines)


@dataclass
class LanguageResult:
    rows: list[TextScore]
    summary: dict[str, Any]
    markdown: str


def score_labels(labels: LabelSet, texts: Mapping[str, str], parser: InstructionParser) -> list[TextScore]:
    """Parse every labelled text (in id order) and score it; a label without its text is an error."""
    missing = sorted(set(labels.labels) - set(texts))
    if missing:
        raise KeyError(f"{len(missing)} labelled ids have no text, e.g. {missing[0]}")
    known = labels.known()
    return [score_text(k, lab, parser.parse(texts[k], known), labels.roads) for k, lab in sorted(labels.labels.items())]


def run_language(
    texts_path: Path = REAL_TEXTS, labels_path: Path = LABELS, parser: InstructionParser | None = None
) -> LanguageResult:
    """Score the labelled real texts with the parser (the service's, MiniLM included, by default)."""
    if parser is None:
        from services.bench.localize import default_parser

        parser = default_parser()
    labels = load_labels(labels_path)
    rows = score_labels(labels, load_texts(texts_path), parser)
    summary = summarise(rows)
    return LanguageResult(rows, summary, markdown(summary))


if __name__ == "__main__":  # python -m services.bench.language …  (same as geonav bench language)
    import sys

    from services.cli.main import main

    raise SystemExit(main(["bench", "language", *sys.argv[1:]]))
