"""The description checker on hand-built scenes: each relation, and ambiguity is rejected."""

from __future__ import annotations

from services.simulator.synth.checker import Constraint, GroundTruth, Kind, matching, singles_out
from services.simulator.world import GroundTruthObject
from shared.geometry import Point2D
from shared.schemas.vocab import Color, LandmarkCategory, ObjectClass

K = Kind


def box(oid, cls, x, y, lx, ly, name="", category=None, **attrs):
    poly = (
        Point2D(x - lx / 2, y - ly / 2),
        Point2D(x + lx / 2, y - ly / 2),
        Point2D(x + lx / 2, y + ly / 2),
        Point2D(x - lx / 2, y + ly / 2),
    )
    return GroundTruthObject(
        id=oid,
        object_class=cls,
        object_type=cls.value,
        position=Point2D(x, y),
        z=0.0,
        dimensions=(lx, ly, 2.0),
        polygon=poly,
        name=name,
        category=category,
        attributes=attrs,
    )


def car(oid, x, y, color, **attrs):
    return box(oid, ObjectClass.CAR, x, y, 4.5, 1.8, color=color, **attrs)


def scene():
    """A west–east road at y=0 (8 m wide), a library north of it, its lot east of it with a row of 4 cars,
    a house across the road from the library, two kerb cars on the road."""
    road = box(0, ObjectClass.ROAD, 0, 0, 400, 8, name="Walsall Road", category=LandmarkCategory.ROAD, axis="h")
    cross = box(1, ObjectClass.ROAD, 100, 0, 8, 400, name="Regina Drive", category=LandmarkCategory.ROAD, axis="v")
    lib = box(
        2,
        ObjectClass.BUILDING,
        0,
        25,
        30,
        20,
        name="Perry Barr Library",
        category=LandmarkCategory.BUILDING,
        facing="south",
        roof_color="white",
    )
    lot = box(3, ObjectClass.PARKING_LOT, 40, 25, 30, 20, serves="Perry Barr Library", rows=1)
    row = [
        car(10 + i, 30 + 3 * i, 25, c, row_id="lot3:r0", row=0, rows=1, row_axis="h", parked="lot")
        for i, c in enumerate(["red", "dark_red", "gray", "red"])
    ]
    house = box(
        20,
        ObjectClass.BUILDING,
        0,
        -16,
        10,
        8,
        roof_color="brown",
        road="Walsall Road",
        road_side="south",
        kind="house",
    )
    house2 = box(
        21,
        ObjectClass.BUILDING,
        20,
        -16,
        10,
        8,
        roof_color="brown",
        road="Walsall Road",
        road_side="south",
        kind="house",
    )
    kerb = [
        car(30, -20, -2.5, "white", parked="kerb", row_id="k1", row_axis="h", road="Walsall Road"),
        car(31, 80, -2.5, "white", parked="kerb", row_id="k1", row_axis="h", road="Walsall Road"),
    ]
    return GroundTruth([road, cross, lib, lot, *row, house, house2, *kerb])


def c(kind, **kw):
    return Constraint(kind=kind, **kw)


CAR = c(K.CLASS, classes=(ObjectClass.CAR,))


def test_between_and_ordinal_in_a_lot_row():
    gt = scene()
    dark = [CAR, c(K.COLOR, color=Color.DARK_RED), c(K.IN_LOT, landmark="Perry Barr Library")]
    assert singles_out(dark, gt, 11)
    between = [CAR, c(K.COLOR, color=Color.GRAY), c(K.BETWEEN, colors=(Color.RED, Color.DARK_RED))]
    assert singles_out(between, gt, 12)
    # two red cars in the lot: colour alone is ambiguous, the ordinal decides
    red = [CAR, c(K.COLOR, color=Color.RED), c(K.IN_LOT, landmark="Perry Barr Library")]
    assert matching(red, gt) == [10, 13]
    assert not singles_out(red, gt, 10)
    assert singles_out([*red, c(K.ORDINAL, index=1, direction="west")], gt, 10)
    assert singles_out([*red, c(K.ORDINAL, index=1, direction="east")], gt, 13)
    assert singles_out([*red, c(K.ROW, index=0, count=1, axis="h"), c(K.ORDINAL, index=4, direction="west")], gt, 13)


def test_road_relations():
    gt = scene()
    on = [CAR, c(K.COLOR, color=Color.WHITE), c(K.ON_ROAD, road="Walsall Road")]
    assert matching(on, gt) == [30, 31]
    assert singles_out([*on, c(K.CORNER, road="Walsall Road", road2="Regina Drive")], gt, 31)
    assert singles_out([*on, c(K.SIDE_OF, landmark="Perry Barr Library", direction="south")], gt, 30)
    assert singles_out([*on, c(K.IN_FRONT_OF, landmark="Perry Barr Library")], gt, 30)
    assert not matching([*on, c(K.IN_LOT, landmark="Perry Barr Library")], gt)


def test_building_relations():
    gt = scene()
    house = [c(K.CLASS, classes=(ObjectClass.BUILDING,)), c(K.COLOR, color=Color.BROWN)]
    assert matching(house, gt) == [20, 21]
    assert singles_out([*house, c(K.ACROSS_FROM, landmark="Perry Barr Library")], gt, 20) is False  # both across
    assert singles_out([*house, c(K.NTH_FROM_CORNER, road="Walsall Road", road2="Regina Drive", index=1)], gt, 21)
    lot = [c(K.CLASS, classes=(ObjectClass.PARKING_LOT,)), c(K.NEXT_TO, landmark="Perry Barr Library")]
    assert singles_out(lot, gt, 3)
    assert singles_out(
        [c(K.CLASS, classes=(ObjectClass.PARKING_LOT,)), c(K.SIDE_OF, landmark="Perry Barr Library", direction="east")],
        gt,
        3,
    )
    # the library is not a target: named objects never match a CLASS constraint
    assert not matching([c(K.CLASS, classes=(ObjectClass.BUILDING,)), c(K.COLOR, color=Color.WHITE)], gt)


def test_next_to_is_not_across_the_road():
    gt = scene()
    near = [c(K.CLASS, classes=(ObjectClass.BUILDING,)), c(K.NEXT_TO, landmark="Perry Barr Library")]
    assert matching(near, gt) == []  # the houses are 12 m away but across the road


def test_unknown_landmark_matches_nothing():
    gt = scene()
    assert matching([CAR, c(K.IN_LOT, landmark="Nowhere")], gt) == []


def test_constraints_round_trip_as_json():
    x = c(K.BETWEEN, colors=(Color.RED, Color.GRAY))
    assert Constraint.model_validate(x.to_json()) == x


def test_houses_are_counted_from_a_corner_only_up_to_the_next_junction():
    """Main Road runs north–south; Elm Street crosses at y=0, Oak Lane at y=50. The west row north of
    Oak Lane is not 'the 1st/2nd from the corner with Elm Street': another junction lies in between."""
    from services.simulator.synth.checker import house_rank_from_corner

    road = box("r1", ObjectClass.ROAD, 0, 100, 8, 300, name="Main Road", category=LandmarkCategory.ROAD, axis="v")
    elm = box("r2", ObjectClass.ROAD, 0, 0, 300, 8, name="Elm Street", category=LandmarkCategory.ROAD, axis="h")
    oak = box("r3", ObjectClass.ROAD, 0, 50, 300, 8, name="Oak Lane", category=LandmarkCategory.ROAD, axis="h")

    def house(oid, y):
        return box(oid, ObjectClass.BUILDING, -12, y, 8, 8, kind="house", road="Main Road", road_side="west")

    near, beyond = house("h1", 15), house("h2", 70)
    gt = GroundTruth([road, elm, oak, near, beyond])
    assert house_rank_from_corner(near, "Main Road", "Elm Street", gt) == 1
    assert house_rank_from_corner(beyond, "Main Road", "Elm Street", gt) is None
    assert house_rank_from_corner(beyond, "Main Road", "Oak Lane", gt) == 1
