"""The offline instruction parser: targets, colours, landmarks, relations, op chains."""

from __future__ import annotations

import pytest

from services.reasoner.parsing import InstructionParser, KnownLandmark
from services.reasoner.parsing.colors import body_colors, groups, part_colors
from services.reasoner.parsing.landmarks import LandmarkGrounder
from services.reasoner.parsing.text import normalize, tokenize
from shared.schemas import Color, ObjectClass, OpMethod, Relation, bind_chain, parse_chain

NAMES = [
    "National Probation Service",
    "Walsall Road",
    "Teddington Grove",
    "McDonald's",
    "Johnsons Apparel Master",
    "One Stop",
    "Cliveden Avenue",
    "Perry Barr Greyhound Stadium",
    "Perry Barr Footpath",
    "BMTR",
    "NCF Distribution",
    "Regina Drive",
    "Alexander Gardens",
]


@pytest.fixture(scope="module")
def parser() -> InstructionParser:
    return InstructionParser()


def words(text: str) -> list[str]:
    return [t.text for t in tokenize(normalize(text))]


# --- text -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("raw", "expected"),
    [
        ("onWalsall Road", "on Walsall Road"),
        ("Cliveden Ave.There is", "Cliveden Ave. There is"),
        ("McDonald’s", "McDonalds"),
        ("it's the car", "it is the car"),
        ("a\x00b\u200bc", "a b c"),
        ("B&Q", "B and Q"),
    ],
)
def test_normalize(raw, expected):
    assert normalize(raw) == expected


def test_normalize_bounds_length():
    assert len(normalize("x" * 10_000)) == 2000


# --- landmark grounding -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "name"),
    [
        ("the house on Teddlington Grove", "Teddington Grove"),
        ("parked onWalsall Road", "Walsall Road"),
        ("next to mc donalds", "McDonald's"),
        ("next to the McDonalds's building", "McDonald's"),
        ("facing Johnson's Master Apparel", "Johnsons Apparel Master"),
        ("at the One-Stop building", "One Stop"),
        ("along Clevedon avenue", "Cliveden Avenue"),
        ("on Wallsal road", "Walsall Road"),
        ("a house on Teddington Road", "Teddington Grove"),
        ("the national probation service building", "National Probation Service"),
        ("right of the BMTR building", "BMTR"),
    ],
)
def test_grounding_is_typo_and_case_tolerant(text, name):
    norm = normalize(text)
    found = LandmarkGrounder(NAMES).find(tokenize(norm), norm)
    assert [m.name for m in found] == [name]


@pytest.mark.parametrize(
    "text",
    [
        "the white car next to the red car",
        "one stop sign",  # generic words of "One Stop" do not make a mention ... unless adjacent as a name
        "the region near the wall",
        "the track behind the building",
        "national service",
    ],
)
def test_no_spurious_landmarks(text):
    norm = normalize(text)
    found = LandmarkGrounder([n for n in NAMES if n != "One Stop"]).find(tokenize(norm), norm)
    assert found == []


def test_perry_barr_names_are_told_apart():
    g = LandmarkGrounder(NAMES)
    norm = normalize("left of the Perry Barr footpath, near the Perry Barr Greyhound Stadium track")
    assert [m.name for m in g.find(tokenize(norm), norm)] == ["Perry Barr Footpath", "Perry Barr Greyhound Stadium"]


def test_landmarks_in_order_of_first_mention(parser):
    d = parser.parse("Across the street from One Stop, on Walsall Road near One Stop and McDonald's", NAMES)
    assert d.parsed.landmarks == ["One Stop", "Walsall Road", "McDonald's"]


def test_resolve_free_text_names():
    g = LandmarkGrounder(NAMES)
    assert g.resolve("walsall rd") == "Walsall Road"
    assert g.resolve("MCDONALDS") == "McDonald's"
    assert g.resolve("the moon") is None


# --- colours ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("phrase", "colours"),
    [
        ("multi-colored white and blue", [Color.WHITE, Color.BLUE]),
        ("dark gray or black", [Color.GRAY, Color.BLACK]),
        ("grayish brown", [Color.BROWN]),
        ("reddish", [Color.RED]),
        ("very light bright blue", [Color.LIGHT_BLUE]),
        ("blue green", [Color.LIGHT_BLUE]),
        ("maroon", [Color.DARK_RED]),
        ("dark red", [Color.DARK_RED]),
        ("brick red", [Color.RED]),
        ("grey", [Color.GRAY]),
        ("turquoise colored", [Color.LIGHT_BLUE]),
        ("navy", [Color.DARK_BLUE]),
        ("white /grey", [Color.WHITE, Color.GRAY]),
        ("tan", [Color.BEIGE]),
    ],
)
def test_colour_phrases(phrase, colours):
    assert body_colors(groups(words(phrase))) == colours


def test_colour_before_a_part_belongs_to_the_part():
    found = groups(words("the grey roof, white building"))
    assert part_colors(found, "roof") == [Color.GRAY]
    assert body_colors(found) == [Color.WHITE]
    found = groups(words("a red-walled, brown-roofed building"))
    assert body_colors(found) == [Color.RED] and part_colors(found, "roof") == [Color.BROWN]


# --- targets ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "cls", "colours"),
    [
        (
            "The large white building across the street from the National Probation Service building.",
            "building",
            ["white"],
        ),
        ("A multi-colored white and blue building with a gray roof", "building", ["white", "blue"]),
        ("it is a building with a black roof consisting of many units", "building", []),
        (
            "With Cliveden Avenue in the top right corner, it is the black car parked to the right of a red car.",
            "car",
            ["black"],
        ),
        (
            "On Regina Drive in the parking lot of the Mcdonald's this gray car is right next to the building.",
            "car",
            ["gray"],
        ),
        ("The black and silver that parked under the tree on the side of the building.", "car", ["black", "silver"]),
        (
            "From Cliveden Road heading down Teddington Grove this is the fourth building on the left. It is white.",
            "building",
            ["white"],
        ),
        (
            "Two cars, one gray car, and one black van behind it parked next to another white car",
            "car",
            ["gray", "black"],
        ),
        ("The house near the circular parking lot with a black and a white car facing it", "building", []),
        ("A turquoise colored van in the parking lot of a white house", "van_truck", ["light_blue"]),
        ("A building with brown roof and white wall situated along the road", "building", ["white"]),
        ("Find the dark red car in the middle row of the lot", "car", ["dark_red"]),
        ("The lorry by the gate", "van_truck", []),
        ("Two vehicles are marked here. these are the 2nd and 3rd cars from the right", "car", []),
    ],
)
def test_target_class_and_colours(parser, text, cls, colours):
    t = parser.parse(text, NAMES).parsed.target
    assert t.object_class.value == cls
    assert [c.value for c in t.colors] == colours


def test_roof_and_shape_attributes(parser):
    t = parser.parse("An L-shaped brown building with a brown roof behind the One Stop", NAMES).parsed.target
    assert t.attributes["roof"] == "brown"
    assert t.attributes["shape"] == "l_shaped"
    t = parser.parse("The small white shed", NAMES).parsed.target
    assert t.attributes == {"size": "small", "kind": "shed"}


def test_unknown_text_is_other_with_a_valid_chain(parser):
    d = parser.parse("?!", NAMES).parsed
    assert d.target.object_class is ObjectClass.OTHER
    bind_chain(parse_chain([op.json_dict() for op in d.op_chain]))


# --- primary landmark, relations, chain -------------------------------------------------------


def test_primary_prefers_non_road_then_the_road_it_is_on(parser):
    assert parser.parse("The car on Walsall Road next to One Stop", NAMES).parsed.primary_landmark == "One Stop"
    d = parser.parse("From Cliveden Road heading down Teddington Grove this is the fourth house", NAMES)
    assert d.parsed.primary_landmark == "Teddington Grove"
    roads = [KnownLandmark("Queen Square", road=True), KnownLandmark("Kings Road", road=True)]
    assert parser.parse("The van on Kings Road near Queen Square", roads).parsed.primary_landmark == "Kings Road"


def test_side_relative_to_the_primary(parser):
    d = parser.parse("On Walsall Road, north of the One Stop, this white car is between two trucks", NAMES)
    assert d.primary_side == "north"
    assert Relation.NORTH_OF in d.parsed.relations and Relation.BETWEEN in d.parsed.relations


def test_landmark_names_give_no_direction(parser):
    d = parser.parse("The car at West Midlands Police Custody Suite", ["West Midlands Police Custody Suite"])
    assert Relation.WEST_OF not in d.parsed.relations


def test_paper_example_chain(parser):
    """The paper's case 5: the lot's cars, the middle row, the colour as its check, then the neighbours."""
    text = (
        "Find the dark red car in the middle row of the West Midlands Police Custody Suite parking lot, "
        "between a red car and a gray car."
    )
    d = parser.parse(text, ["West Midlands Police Custody Suite"]).parsed
    assert d.target.object_class is ObjectClass.CAR and d.target.colors == [Color.DARK_RED]
    methods = [op.method for op in d.op_chain]
    assert methods == [
        OpMethod.GET_GEONODE_BY_NAME,
        OpMethod.GET_CHILD_NODES,  # the anchor and what it contains or adjoins ...
        OpMethod.FILTER_BY_CLASS,  # ... its parking lot (the anchor itself when it is one)
        OpMethod.NEAREST_TO,
        OpMethod.GET_CHILD_NODES,  # the lot's cars
        OpMethod.FILTER_BY_CLASS,
        OpMethod.SELECT_ORDINAL,  # the middle row, counted over every car of the lot
        OpMethod.FILTER_BY_ATTRIBUTE,  # then the colour
        OpMethod.FILTER_BY_RELATION,
        OpMethod.NEAREST_TO,
    ]
    assert d.op_chain[1].kwargs["include_self"] is True and d.op_chain[2].args == ["parking_lot"]
    assert d.op_chain[6].args == ["middle", "top", "row"]
    rel = d.op_chain[8].kwargs
    assert rel["relation"] == "between" and {rel["color"], rel["other_color"]} == {"red", "gray"}
    between = [s for s in d.surroundings if s.relation is Relation.BETWEEN]
    assert [s.colors for s in between] == [[Color.RED], [Color.GRAY]]


def test_ordinal_from_a_side(parser):
    d = parser.parse("The gray car that is 1st from the top in the column of 4 cars next to One Stop", NAMES)
    ordinal = next(op for op in d.parsed.op_chain if op.method is OpMethod.SELECT_ORDINAL)
    assert ordinal.args == [1, "top", "object"]
    methods = [op.method for op in d.parsed.op_chain]
    assert methods.index(OpMethod.SELECT_ORDINAL) < methods.index(OpMethod.FILTER_BY_ATTRIBUTE)  # count, then check


def test_building_chain_filters_on_the_roof_colour(parser):
    d = parser.parse("The white house with a red roof on Teddington Grove", NAMES).parsed
    colour = next(op for op in d.op_chain if op.method is OpMethod.FILTER_BY_ATTRIBUTE)
    assert colour.args == ["color", "red"]


def test_no_landmark_chain_ends_nearest_to_the_uav(parser):
    d = parser.parse("the blue car", []).parsed
    assert d.primary_landmark is None
    assert d.op_chain[0].method is OpMethod.FILTER_BY_CLASS
    assert d.op_chain[-1].method is OpMethod.NEAREST_TO and d.op_chain[-1].args == ["uav"]


def test_exactly_seven_fields(parser):
    """The six fields of the reasoner issue §1, and ``unused``: the issue's "Understanding that
    generalises" item 2 wants a relation the chain cannot express reported in the parse result."""
    dumped = parser.parse("the red car near One Stop", NAMES).parsed.json_dict()
    assert set(dumped) == {
        "target",
        "landmarks",
        "primary_landmark",
        "surroundings",
        "relations",
        "op_chain",
        "unused",
    }
    assert set(dumped["target"]) == {"class", "colors", "attributes"}


def test_parse_is_deterministic(parser):
    text = "The black car between a red car and a white car behind the national probation service"
    a = parser.parse(text, NAMES).parsed.model_dump_json()
    b = InstructionParser().parse(text, NAMES).parsed.model_dump_json()
    assert a == b


class _Semantic:
    """A stand-in for MiniLM: classes only the words it knows."""

    loaded = True

    def classify(self, word):
        return {"bungalowette": ObjectClass.BUILDING}.get(word)


def test_unknown_head_noun_uses_the_semantic_classifier():
    p = InstructionParser(_Semantic())  # type: ignore[arg-type]
    assert p.parse("The bungalowette with a red roof", NAMES).parsed.target.object_class is ObjectClass.BUILDING
    assert (
        InstructionParser().parse("The bungalowette with a red roof", NAMES).parsed.target.object_class.value == "other"
    )


def test_long_name_lists_give_the_same_mentions(parser):
    many = NAMES + [f"Landmark {k} {w}" for k, w in enumerate(["Road", "Avenue", "Hall", "Stores", "Park"] * 100)]
    for text in (
        "The car on Walsall Road across from mc donalds",
        "facing Johnson's Master Apparel near the Perry Barr footpath",
        "the house on Landmark 17 Hall next to One-Stop",
    ):
        few = parser.parse(text, NAMES).parsed.landmarks
        assert parser.parse(text, many).parsed.landmarks[: len(few)] == few or "Landmark" in text
    assert parser.parse("the house on Landmark 17 Hall", many).parsed.landmarks == ["Landmark 17 Hall"]
