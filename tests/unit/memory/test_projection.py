"""Node positions come from perception's world polygons: no re-projection, no mirroring, no half scale.

Detections are built from ground-truth rectangles exactly as perception builds them — world corners →
image pixels with ``world_to_image``, snapped to pixel centres, back with ``image_to_world`` — from
poses at several headings and altitudes; the HSG must put each car where it really is.
"""

from __future__ import annotations

import math

import pytest

from services.memory.hsg.graph import SceneGraph
from shared.geometry import Pose4D, gsd
from tests.unit.memory.helpers import priors, seen, truth_car


@pytest.mark.parametrize("yaw", [0.0, 0.7, math.pi / 2, math.pi, -2.0])
@pytest.mark.parametrize("altitude", [30.0, 50.0, 80.0])
def test_nodes_sit_at_the_ground_truth(yaw, altitude):
    pose = Pose4D(200.0, 200.0, altitude, yaw)
    cars = [
        truth_car("ne", 215.0, 215.0),  # +15 m east, +15 m north of the UAV
        truth_car("w", 187.0, 203.0, heading=0.3),
        truth_car("s", 198.0, 187.0, heading=-1.2),
    ]
    g = SceneGraph(priors())
    dets = seen(cars, pose)
    assert len(dets) == 3
    g.apply(dets, 0)
    tol = gsd(altitude, 512)  # pixel snapping of the outline
    by_pos = sorted(g.objects.values(), key=lambda n: n.centroid)
    for node, truth in zip(by_pos, sorted(cars, key=lambda c: c.centre), strict=True):
        assert math.dist(node.centroid, truth.centre) < 1e-6  # the centroid projects exactly
        ax, ay = truth.outline()[0]
        assert min(math.dist((ax, ay), tuple(p)) for p in node.outline) < tol * 1.5
        assert abs(node.length - 4.6) < 1e-9 and abs(node.width - 1.8) < 1e-9


def test_the_reference_mirroring_bug_does_not_happen():
    """The reference put a box at +20 E, +20 N of the drone at −10 E, +10 N (mirrored, half scale)."""
    pose = Pose4D(100.0, 100.0, 50.0, math.pi / 2)
    g = SceneGraph(priors())
    g.apply(seen([truth_car("a", 120.0, 120.0)], pose), 0)
    (node,) = g.objects.values()
    assert node.centroid[0] == pytest.approx(120.0) and node.centroid[1] == pytest.approx(120.0)
    assert math.dist(node.centroid, (90.0, 110.0)) > 25


def test_the_same_car_from_opposite_headings_is_one_node_at_the_truth():
    g = SceneGraph(priors())
    car = truth_car("a", 150.0, 160.0, heading=0.4)
    for step, yaw in enumerate((0.0, math.pi / 2, math.pi, -math.pi / 2)):
        g.apply(seen([car], Pose4D(140.0 + step, 150.0, 50.0, yaw)), step)
    (node,) = g.objects.values()
    assert node.sightings == 4
    assert math.dist(node.centroid, car.centre) < 1e-6
