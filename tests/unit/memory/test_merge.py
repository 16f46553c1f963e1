"""Node merging: the paper's score behind a spatial gate (and the paper's failure case 5)."""

from __future__ import annotations

import math
import random

import pytest

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.merge import MergeConfig, Sighting, merge_score, passes_gate, semantic_similarity
from services.memory.toyscene import BAY_M, embedding_of
from shared.geometry import Pose4D
from shared.schemas import Color, ObjectClass
from tests.unit.memory.helpers import car, priors, seen, truth_car


def test_repeated_sightings_from_different_poses_merge_into_one_node():
    g = SceneGraph(priors())
    target = truth_car("t", 200.0, 200.0, Color.RED, heading=0.2)
    rng = random.Random(3)
    for step in range(8):
        pose = Pose4D(200 + rng.uniform(-25, 25), 200 + rng.uniform(-25, 25), rng.uniform(40, 70), rng.uniform(-3, 3))
        dets = seen([target], pose)
        assert len(dets) == 1
        g.apply(dets, step)
    (node,) = g.objects.values()
    assert node.sightings == 8
    assert (node.first_seen, node.last_seen) == (0, 7)
    assert node.color is Color.RED
    assert math.dist(node.centroid, target.centre) < 0.05


def test_confidence_grows_with_sightings():
    g = SceneGraph(priors())
    confs = []
    for step in range(4):
        g.apply([car(100.0 + 0.1 * step, 100.0, score=0.5)], step)
        confs.append(next(iter(g.objects.values())).confidence)
    assert confs == sorted(confs) and confs[0] == pytest.approx(0.5) and confs[-1] == pytest.approx(1 - 0.5**4)


def test_two_adjacent_identical_cars_stay_two_nodes():
    """Failure case 5: side-by-side cars of one colour (one bay apart) are two objects."""
    a, b = truth_car("a", 200.0, 200.0, Color.GRAY), truth_car("b", 200.0 + BAY_M, 200.0, Color.GRAY)
    g = SceneGraph(priors())
    g.apply(seen([a, b], Pose4D(195.0, 190.0, 50.0, math.pi / 2)), 0)
    g.apply(seen([a, b], Pose4D(210.0, 205.0, 50.0, 0.3)), 1)
    g.apply(seen([b], Pose4D(190.0, 210.0, 60.0, -1.0)), 2)
    assert len(g.objects) == 2
    sightings = sorted(n.sightings for n in g.objects.values())
    assert sightings == [2, 3]
    centres = sorted(n.centroid for n in g.objects.values())
    assert math.dist(centres[0], a.centre) < 0.05 and math.dist(centres[1], b.centre) < 0.05


def test_the_paper_score_alone_would_merge_the_neighbours_but_the_gate_does_not():
    cfg = MergeConfig()
    emb = embedding_of(truth_car("x", 0, 0, Color.GRAY))
    g = SceneGraph(priors())
    g.apply([car(100.0, 100.0, Color.GRAY, embedding=emb)], 0)
    node = next(iter(g.objects.values()))
    s = Sighting.of(car(100.0 + BAY_M, 100.0, Color.GRAY, embedding=emb), 0)
    d = BAY_M
    assert merge_score(d * d, semantic_similarity(s, node, cfg), cfg) > cfg.rho  # S says "same"
    assert not passes_gate(s, node, d, cfg)  # the gate says "neighbour"
    g.apply([car(100.0 + BAY_M, 100.0, Color.GRAY, embedding=emb)], 1)
    assert len(g.objects) == 2


def test_two_cars_seen_in_one_frame_are_never_one_node_even_if_overlapping():
    g = SceneGraph(priors())
    g.apply([car(100.0, 100.0), car(100.5, 100.0)], 0)  # an impossible overlap in one frame
    assert len(g.objects) == 2


def test_a_different_class_never_merges():
    g = SceneGraph(priors())
    g.apply([car(100.0, 100.0)], 0)
    g.apply([car(100.0, 100.0, cls=ObjectClass.VAN_TRUCK)], 1)
    assert sorted(n.object_class.value for n in g.objects.values()) == ["car", "van_truck"]


def test_a_different_embedding_nearby_is_a_new_node():
    g = SceneGraph(priors())
    red = embedding_of(truth_car("r", 0, 0, Color.RED))
    blue = embedding_of(truth_car("b", 0, 0, Color.BLUE))
    g.apply([car(100.0, 100.0, Color.RED, embedding=red)], 0)
    g.apply([car(101.5, 100.0, Color.BLUE, embedding=blue)], 1)  # 1.5 m off, not covering the first
    assert len(g.objects) == 2


def test_a_colour_misread_on_the_same_footprint_merges_and_the_majority_colour_wins():
    g = SceneGraph(priors())
    for step, colour in enumerate((Color.WHITE, Color.WHITE, Color.SILVER, Color.BLUE, Color.WHITE)):
        g.apply([car(100.0 + 0.05 * step, 100.0, colour)], step)
    (node,) = g.objects.values()
    assert node.sightings == 5 and node.color is Color.WHITE


def test_parts_of_a_road_seen_in_two_frames_unite():
    g = SceneGraph(priors())
    left = car(100.0, 100.0, None, heading=0.0, length=60.0, width=8.0, cls=ObjectClass.ROAD)
    right = car(140.0, 100.0, None, heading=0.0, length=60.0, width=8.0, cls=ObjectClass.ROAD)
    g.apply([left], 0)
    g.apply([right], 1)
    (node,) = g.objects.values()
    assert node.length == pytest.approx(100.0, abs=0.5)
    assert node.centroid[0] == pytest.approx(120.0, abs=0.5)


def test_self_intersecting_masks_of_an_extended_object_do_not_break_the_frame():
    """Perception can emit bow-tie outlines; repeated sightings of a lot must still merge and apply."""
    from shared.schemas import Detection, ObjectClass
    from tests.unit.memory.helpers import graph_with

    def lot(dx: float) -> Detection:
        # a figure-eight outline (self-intersecting) plus a rectangle, around (50, 50)
        poly = [(30 + dx, 30), (70 + dx, 70), (70 + dx, 30), (30 + dx, 70), (30 + dx, 40), (29 + dx, 30.5)]
        return Detection(
            label=ObjectClass.PARKING_LOT,
            score=0.8,
            box_px=[0, 0, 10, 10],
            world_polygon=poly,
            centroid=(50 + dx, 50),
            area_m2=1000.0,
            length_m=40.0,
            width_m=40.0,
        )

    g = graph_with([], [lot(0.0)], step=0)
    for step in range(1, 5):
        g.apply([lot(0.7 * step)], step)
    lots = [n for n in g.objects.values() if n.object_class is ObjectClass.PARKING_LOT]
    assert len(lots) == 1
