"""The schematic cognitive map: explored area, array layers, the north-up PNG."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from services.memory.hsg.graph import SceneGraph
from services.memory.scm.labels import LabelPlacer, overlap_area
from services.memory.scm.layers import scm_layers, unpack_explored
from services.memory.scm.render import ScmRenderer, block_view
from services.memory.scm.state import CognitiveMap
from services.memory.scm.style import BACKGROUND, CLASS_COLOURS, EXPLORED, EXPLORED_ALPHA, LANDMARK_COLOURS
from shared.geometry import Pose4D
from shared.schemas import Color, LandmarkCategory, ObjectClass
from tests.unit.memory.helpers import box, car, landmark, priors

NE_BUILDING = landmark("North East Tower", box(300, 300, 380, 380))
SW_LOT = landmark("South West Lot", box(20, 20, 100, 100), LandmarkCategory.PARKING_LOT)


def decode(png: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def test_explored_area_is_the_union_of_footprints():
    m = CognitiveMap(priors())
    m.add_observation(0, Pose4D(200, 200, 50, 0.0), 0.0, 512)  # a 100 × 100 m square
    assert m.explored_m2() == pytest.approx(10_000, rel=0.03)
    m.add_observation(1, Pose4D(200, 200, 50, math.pi / 4), 0.0, 512)  # the same square turned 45°
    union = 10_000 + 4 * 0.5 * (50 * (math.sqrt(2) - 1)) ** 2 * 2  # octagon = square + 4 corner triangles
    assert m.explored_m2() == pytest.approx(union, rel=0.03)


def test_layers_grid_is_north_up_and_packed():
    m = CognitiveMap(priors())
    m.add_observation(0, Pose4D(50, 350, 30, 1.0), 0.0, 512)  # north-west corner of the block
    layers = scm_layers(m, [], 2.0)
    assert (layers.width, layers.height, layers.cell_m) == (200, 200, 2.0)
    grid = unpack_explored(layers)
    rows, cols = np.nonzero(grid)
    assert rows.max() < 100 and cols.max() < 100  # top-left quarter: row 0 is the north edge
    assert grid.sum() * 4 == pytest.approx(3600, rel=0.05)
    fine = unpack_explored(scm_layers(m, [], 1.0))
    assert fine.shape == (400, 400) and fine.sum() == pytest.approx(3600, rel=0.05)


def test_layers_list_the_objects():
    g = SceneGraph(priors())
    g.apply([car(100, 100, Color.RED)], 3)
    layers = scm_layers(CognitiveMap(priors()), list(g.objects.values()), 2.0)
    (obj,) = layers.objects
    assert obj.id == "car_0001" and obj.object_class is ObjectClass.CAR and obj.color is Color.RED
    assert obj.position.x == 100 and obj.sightings == 1
    assert "class" in layers.json_dict()["objects"][0]


def _render(size=1024, window=None, with_objects=True, uav=(60.0, 60.0)):
    p = priors(NE_BUILDING, SW_LOT)
    g = SceneGraph(p)
    if with_objects:
        g.apply([car(60, 60, Color.WHITE), car(63, 60, Color.WHITE)], 0)
    m = CognitiveMap(p)
    m.add_observation(0, Pose4D(*uav, 50, math.pi / 2), 0.0, 512)
    r = ScmRenderer(g.landmark_nodes())
    return decode(r.png(m, list(g.objects.values()), size, window)), r, m, g


def test_png_is_north_up_at_the_world_scale():
    img, *_ = _render(uav=(150.0, 100.0))
    assert img.shape == (1024, 1024, 3)
    s = 1024 / 400  # px per metre
    fill = np.array(LANDMARK_COLOURS[LandmarkCategory.BUILDING][0])
    # a pixel inside the north-east building, away from its label: top right of the image
    col, row = round((370 - 0) * s), round((400 - 310) * s)
    assert np.abs(img[row, col].astype(int) - fill).max() <= 2
    # the car at (60, 60), 1.8 m × 4.6 m: bottom left, drawn in the car colour
    patch = img[round((400 - 62.3) * s) : round((400 - 57.7) * s), round(59.1 * s) : round(60.9 * s)]
    red = np.abs(patch.astype(int) - np.array(CLASS_COLOURS[ObjectClass.CAR])).max(axis=2) <= 40
    assert red.mean() > 0.3  # the rest is the 1 px outline
    mirrored = img[round((400 - 62.3) * s) : round((400 - 57.7) * s), round(339.1 * s) : round(340.9 * s)]
    assert not (np.abs(mirrored.astype(int) - np.array(CLASS_COLOURS[ObjectClass.CAR])).max(axis=2) <= 40).any()


def test_explored_area_is_tinted():
    img, *_ = _render(with_objects=False)
    s = 1024 / 400
    inside = img[round((400 - 30) * s), round(105 * s)].astype(float)  # explored, outside any landmark
    outside = img[round((400 - 200) * s), round(250 * s)].astype(float)  # never seen
    assert np.array_equal(outside, BACKGROUND)
    assert np.abs(inside - (outside * (1 - EXPLORED_ALPHA) + np.array(EXPLORED) * EXPLORED_ALPHA)).max() <= 1


def test_window_view_is_centred_on_the_uav():
    img, renderer, m, _ = _render(size=512, window=100.0)
    assert img.shape == (512, 512, 3)
    view = renderer.view_for(m, 512, 100.0)
    assert view.bounds.x_min == pytest.approx(10) and view.bounds.x_max == pytest.approx(110)
    assert view.ppm == pytest.approx(5.12)


def test_render_before_any_pose_and_without_landmarks():
    p = priors()
    img = ScmRenderer([]).render(CognitiveMap(p), [], 256)
    assert img.shape == (256, 256, 3)


def test_labels_avoid_each_other():
    placer = LabelPlacer(400, 400)
    boxes = [placer.place([(200.0, 200.0)], 80, 16) for _ in range(6)]
    assert all(b is not None for b in boxes)
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert overlap_area(a, b) == 0  # six labels at one anchor: all placed apart


def test_block_view_pads_a_non_square_block():
    from shared.geometry import Bounds

    v = block_view(Bounds(0, 0, 400, 200), 800)
    assert v.bounds.width == v.bounds.height == 400 and v.bounds.y_min == -100
