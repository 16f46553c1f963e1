"""Matching and scoring rules of the evaluation."""

from __future__ import annotations

import pytest

from services.perception.evaluation import Scoreboard, TruthObject, in_view
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import Color, ObjectClass

HEADER = ObservationHeader(episode_id="e", step=0, pose=(0.0, 0.0, 50.0, 0.0), ground_level=0.0, image_size=512)


def _det(x, y, label=ObjectClass.CAR, color=Color.RED):
    return Detection(
        label=label,
        score=0.9,
        box_px=[0, 0, 1, 1],
        world_polygon=[(x, y), (x + 1, y), (x, y + 1)],
        centroid=(x, y),
        color=color,
    )


def _car(x, y, length=4.5, color=Color.RED, polygon=None):
    poly = polygon or ((x - 2, y - 1), (x + 2, y - 1), (x + 2, y + 1), (x - 2, y + 1))
    return TruthObject(ObjectClass.CAR, (x, y), length, poly, color)


def test_one_to_one_matching_radius_colour_and_errors():
    board = Scoreboard()
    truth = [_car(0, 0), _car(10, 0, color=Color.BLUE), _car(20, 20)]
    dets = [_det(0.5, 0), _det(0.6, 0), _det(10, 1.5), _det(20, 25), _det(20, 20, label=ObjectClass.VAN_TRUCK)]
    board.add_frame(dets, in_view(truth, HEADER))
    car = board.summary()["classes"]["car"]
    assert (car["tp"], car["fp"], car["fn"]) == (2, 2, 1)  # the duplicate and the far one are false
    assert car["color_accuracy"] == 0.5  # the blue car was called red
    assert car["median_error_m"] == pytest.approx(1.0)
    assert board.summary()["classes"]["van_truck"]["fp"] == 1


def test_radius_is_half_the_length_for_long_objects():
    board = Scoreboard()
    board.add_frame([_det(0, 7)], in_view([_car(0, 0, length=16.0)], HEADER))
    assert board.summary()["classes"]["car"]["tp"] == 1


def test_objects_cut_by_the_border_are_dont_care_and_outside_ones_ignored():
    edge = _car(49.0, 0.0, polygon=((47, -1), (52, -1), (52, 1), (47, 1)))  # centroid inside, polygon not
    outside = _car(80.0, 0.0)
    view = in_view([edge, outside], HEADER)
    assert view.ignored == [edge] and view.scored == []
    board = Scoreboard()
    board.add_frame([_det(49.2, 0)], view)
    board.add_frame([], view)
    car = board.summary()["classes"]["car"]
    assert (car["tp"], car["fp"], car["fn"]) == (0, 0, 0)
