"""The hand-label schema of ``geonav bench language`` and the readers of its two inputs.

Kept apart from the scorer because the schema is the contract with the fixture
(``tests/fixtures/realdata_relation_labels.json``): a label file that does not validate here is
refused before any text is parsed, and the relation kinds are the vocabulary both the labels and
:mod:`services.bench.language_chain` speak.
"""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.reasoner.parsing import KnownLandmark
from shared.schemas.vocab import Color, ObjectClass

REPO = Path(__file__).resolve().parents[2]
REAL_TEXTS = REPO.parent / "shared" / "realdata" / "citynav_val_unseen_birmingham_block_5_instructions.jsonl"
LABELS = REPO / "tests" / "fixtures" / "realdata_relation_labels.json"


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
