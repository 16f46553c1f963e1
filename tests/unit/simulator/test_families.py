"""Layout families: deterministic per seed, every target class, clean geometry; relations on curves."""

from __future__ import annotations

import hashlib
import math
from collections import Counter

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely import LineString, Polygon

from services.simulator.synth import mixed as _mixed  # noqa: F401  (registers the family)
from services.simulator.synth import suburban as _suburban  # noqa: F401
from services.simulator.synth.checker import (
    Constraint,
    GroundTruth,
    Kind,
    centreline_offset,
    holds,
    house_rank_from_corner,
)
from services.simulator.synth.describe import Describer
from services.simulator.synth.family import FAMILIES
from services.simulator.synth.generate import QUOTAS, _candidates, _tree_cover, block_bounds
from services.simulator.synth.names import NamePool
from services.simulator.synth.scene import Scene, centreline_string, parse_centreline, to_ground_truth
from services.simulator.synth.sizes import load_sizes
from services.simulator.synth.streets import bezier
from services.simulator.world import GroundTruthObject
from shared.schemas.vocab import LandmarkCategory, ObjectClass

FAMILY_NAMES = ("suburban", "mixed")


def build(family: str, seed: int, size: float = 400.0) -> Scene:
    scene = Scene("t", block_bounds(0, 1, size), 10.0)
    rng = np.random.default_rng([seed, 0, 1])
    FAMILIES.get(family)(rng, scene, NamePool(np.random.default_rng(seed)), load_sizes(None)).build()
    return scene


def digest(scene: Scene) -> str:
    h = hashlib.sha256()
    for o in scene.objects + scene.decor:
        h.update(repr((o.object_class, o.name, o.polygon, sorted(o.attributes.items()))).encode())
    return h.hexdigest()


#: Buildings (houses, garages, sheds, shops, stores…) a 400 m block has at least.
MIN_BUILDINGS = {"suburban": 250, "mixed": 120}
#: The largest patch of leftover ground, as a share of the block (0.06: 9,600 m², a small field).
MAX_EMPTY_PATCH = {"suburban": 0.06, "mixed": 0.08}


def empty_ground(scene: Scene) -> tuple[float, float]:
    """(share of the block nothing covers, share of its largest connected uncovered patch), at 1 px/m.

    Streets with their pavements, plots, gardens, lots, yards, parks and fields count as covered;
    trees do not (a tree on a field of nothing is still a field of nothing).
    """
    b = scene.bounds
    mask = np.zeros((round(b.height), round(b.width)), np.uint8)

    def fill(poly: list[tuple[float, float]]) -> None:
        pts = np.array([[(x - b.x_min) * 8.0, (b.y_max - y) * 8.0] for x, y in poly])
        cv2.fillPoly(mask, [np.round(pts).astype(np.int32)], 255, shift=3)

    for r in scene.roads:
        fill(list(r.footprint(2.0).exterior.coords))
    for o in scene.objects + scene.decor:
        if o.object_class is not ObjectClass.TREE_VEGETATION:
            fill(o.polygon)
    free = (mask == 0).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(free, connectivity=4)
    largest = int(stats[1:, cv2.CC_STAT_AREA].max()) if n > 1 else 0
    return float(free.mean()), largest / free.size


def described(scene: Scene, seed: int) -> Counter[ObjectClass]:
    """Targets the generator's describer can describe, per class, up to the block quota (as build_block)."""
    _tree_cover(scene)
    objects = scene.ground_truth()
    describer = Describer(GroundTruth(objects), scene.bounds, np.random.default_rng([seed, 0, 2]))
    out: Counter[ObjectClass] = Counter()
    for cls, cands in _candidates(objects).items():
        for o in cands:
            if out[cls] >= QUOTAS[cls]:
                break
            if describer.describe(o, 1):
                out[cls] += 1
    return out


@pytest.mark.parametrize("seed", [3, 5])
@pytest.mark.parametrize("family", FAMILY_NAMES)
def test_block_is_dense(family: str, seed: int) -> None:
    """A 400 m block is built up like a real one: many buildings, no fields of leftover grass."""
    scene = build(family, seed)
    buildings = [o for o in scene.objects if o.object_class is ObjectClass.BUILDING]
    assert len(buildings) >= MIN_BUILDINGS[family]
    share, largest = empty_ground(scene)
    assert share < 0.3, share
    assert largest < MAX_EMPTY_PATCH[family], largest


@pytest.mark.parametrize("seed", [3, 5])
@pytest.mark.parametrize("family", FAMILY_NAMES)
def test_every_quota_class_described(family: str, seed: int) -> None:
    scene = build(family, seed)
    got = described(scene, seed)
    assert {cls: got[cls] for cls in QUOTAS} == QUOTAS


@pytest.mark.parametrize("seed", [3, 5, 6])
def test_retail_park_and_stadium_share_one_side(seed: int) -> None:
    """Stores, their car parks and the stadium all stand on one side of the bus-lane main road."""
    scene = build("mixed", seed)
    main = next(o for o in scene.objects if o.object_class is ObjectClass.ROAD and o.attributes.get("bus_lane"))
    line = LineString(parse_centreline(str(main.attributes["centreline"])))
    retail = [
        o for o in scene.objects if o.attributes.get("kind") == "landmark" and o.attributes.get("road") == main.name
    ]
    stadium = [o for o in retail if o.name.endswith("Stadium")]
    stores = [o for o in retail if o.category is LandmarkCategory.POI]
    assert stadium and len(stores) >= 4
    sides = {math.copysign(1.0, centreline_offset(line, *o.position)[1]) for o in retail}
    assert len(sides) == 1
    shared = [o for o in scene.objects if o.object_class is ObjectClass.PARKING_LOT and int(o.attributes["rows"]) >= 5]
    assert len(shared) >= 2  # two big shared car parks (or one and the stadium's)


@pytest.mark.parametrize("family", FAMILY_NAMES)
def test_same_seed_same_block(family: str) -> None:
    assert digest(build(family, 3)) == digest(build(family, 3))
    assert digest(build(family, 3)) != digest(build(family, 4))


@pytest.mark.parametrize("family", FAMILY_NAMES)
def test_every_target_class(family: str) -> None:
    scene = build(family, 5)
    classes = {o.object_class for o in scene.objects if not o.name}
    for cls in (ObjectClass.CAR, ObjectClass.VAN_TRUCK, ObjectClass.BUILDING, ObjectClass.PARKING_LOT):
        assert cls in classes, cls
    houses = [o for o in scene.objects if o.attributes.get("kind") == "house" and o.attributes.get("road")]
    assert houses, "no houses facing a street"
    assert {"roof_color", "roof_shape", "road_side", "facing", "plot"} <= set(houses[0].attributes)


@pytest.mark.parametrize("family", FAMILY_NAMES)
def test_roads_valid_and_clear_of_buildings(family: str) -> None:
    scene = build(family, 6)
    roads = [Polygon(o.polygon) for o in scene.objects if o.object_class is ObjectClass.ROAD]
    assert roads and all(r.is_valid and r.area > 100.0 for r in roads)
    for o in scene.objects:
        if o.object_class is ObjectClass.BUILDING:
            b = Polygon(o.polygon)
            assert all(b.intersection(r).area < 0.5 for r in roads), (o.id, o.attributes)


def _obj(
    oid: int, cls: ObjectClass, poly: list[tuple[float, float]], name: str = "", **attrs: object
) -> GroundTruthObject:
    from services.simulator.synth.scene import SceneObject

    o = SceneObject(cls, cls.value, poly, 5.0, name=name, attributes=dict(attrs))  # type: ignore[arg-type]
    o.id = oid
    if name:
        o.category = LandmarkCategory.ROAD
    return to_ground_truth(o, 0.0)


def _square(x: float, y: float, r: float = 3.0) -> list[tuple[float, float]]:
    return [(x - r, y - r), (x + r, y - r), (x + r, y + r), (x - r, y + r)]


def test_relations_on_a_curved_road() -> None:
    """A road bending through 90° (east, then north); a straight cross road at its start."""
    pts = bezier((0.0, 0.0), [(100.0, 0.0)], (100.0, 100.0), 32)
    line = LineString(pts)
    curve = _obj(
        0,
        ObjectClass.ROAD,
        list(line.buffer(4.0, cap_style="flat").exterior.coords[:-1]),
        "Bend Road",
        centreline=centreline_string(pts),
    )
    cross = _obj(
        1,
        ObjectClass.ROAD,
        [(-4.0, -100.0), (4.0, -100.0), (4.0, 100.0), (-4.0, 100.0)],
        "Cross Street",
        axis="v",
        center=0.0,
    )
    objs = [curve, cross]
    # Houses on the outer (south/east) side, counted from the cross road along the curve.
    for k, s in enumerate((20.0, 40.0, 60.0, 120.0)):
        p = line.interpolate(s)
        a, b = line.interpolate(s - 0.5), line.interpolate(s + 0.5)
        tx, ty = float(b.x - a.x), float(b.y - a.y)
        n = math.hypot(tx, ty)
        hx, hy = float(p.x) + ty / n * 12.0, float(p.y) - tx / n * 12.0  # right of the direction
        side = "south" if s < 60.0 else "east"
        objs.append(
            _obj(
                10 + k,
                ObjectClass.BUILDING,
                _square(hx, hy),
                kind="house",
                road="Bend Road",
                road_side=side,
                roof_color="red",
            )
        )
    gt = GroundTruth(objs)
    ranks = [house_rank_from_corner(gt.by_id[10 + k], "Bend Road", "Cross Street", gt) for k in range(4)]
    assert ranks == [1, 2, 3, 4]
    south = Constraint(kind=Kind.ROAD_SIDE, road="Bend Road", direction="south")
    assert [o.id for o in objs if o.object_class is ObjectClass.BUILDING and holds(south, o, gt)] == [10, 11]
    east = Constraint(kind=Kind.ROAD_SIDE, road="Bend Road", direction="east")
    assert holds(east, gt.by_id[13], gt) and not holds(east, gt.by_id[10], gt)
    # A road with no line (not in the map, or a roundabout disc) gives False, never an error.
    assert house_rank_from_corner(gt.by_id[10], "Nowhere", "Cross Street", gt) is None
    disc = _obj(2, ObjectClass.ROAD, _square(300.0, 300.0, 10.0), "Ring", kind="roundabout")
    gt2 = GroundTruth([*objs, disc])
    assert not holds(Constraint(kind=Kind.ROAD_SIDE, road="Ring", direction="east"), gt2.by_id[13], gt2)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-50.0, 50.0),
    st.floats(-40.0, 40.0).filter(lambda d: abs(d) > 0.5),
    st.floats(0.05, 0.95),
)
def test_offset_recovers_a_point_set_off_the_centreline(bend: float, dist: float, t: float) -> None:
    pts = bezier((0.0, 0.0), [(60.0, bend)], (120.0, 0.0), 48)
    line = LineString(pts)
    s = t * line.length
    p = line.interpolate(s)
    a, b = line.interpolate(max(0.0, s - 0.5)), line.interpolate(min(line.length, s + 0.5))
    tx, ty = float(b.x - a.x), float(b.y - a.y)
    n = math.hypot(tx, ty)
    x, y = float(p.x) - ty / n * dist, float(p.y) + tx / n * dist  # + dist: left of the direction
    radius = 60.0**2 / (2.0 * abs(bend)) if abs(bend) > 1e-6 else math.inf
    if abs(dist) > 0.5 * radius:
        return  # inside a tight bend the nearest point is elsewhere on the curve
    along, off, _, _ = centreline_offset(line, x, y)
    assert math.copysign(1.0, off) == math.copysign(1.0, dist)
    assert abs(abs(off) - abs(dist)) < 0.5
    assert abs(along - s) < 2.0 + abs(dist) * 0.2
