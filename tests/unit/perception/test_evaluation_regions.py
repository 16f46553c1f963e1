"""Evaluation rules for regions (containment) and hidden objects (don't care)."""

from __future__ import annotations

from services.perception.evaluation import Scoreboard, TruthObject, in_view
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import ObjectClass

HEADER = ObservationHeader(episode_id="e", step=0, pose=(0.0, 0.0, 50.0, 0.0), ground_level=0.0, image_size=512)


def _det(x, y, label, area=100.0):
    return Detection(
        label=label,
        score=0.9,
        box_px=[0, 0, 1, 1],
        world_polygon=[(x, y), (x + 1, y), (x, y + 1)],
        centroid=(x, y),
        area_m2=area,
    )


def _box(label, x0, y0, x1, y1, length=None):
    poly = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
    return TruthObject(label, ((x0 + x1) / 2, (y0 + y1) / 2), length or max(x1 - x0, y1 - y0), poly)


def test_a_road_running_out_of_the_frame_is_matched_by_containment():
    road = _box(ObjectClass.ROAD, -200.0, -4.0, 300.0, 4.0)  # centroid far outside the 100 m frame
    view = in_view([road], HEADER)
    assert view.scored == [road]
    board = Scoreboard()
    board.add_frame([_det(10.0, 1.0, ObjectClass.ROAD), _det(-30.0, 0.0, ObjectClass.ROAD, 50.0)], view)
    s = board.summary()["classes"]["road"]
    assert (s["tp"], s["fp"], s["fn"]) == (1, 1, 0)  # the second piece of the same road is a false positive
    assert s["median_error_m"] is None  # no centroid error for regions


def test_a_region_barely_in_view_is_dont_care():
    corner = _box(ObjectClass.PARKING_LOT, 45.0, 45.0, 120.0, 120.0)  # 25 m² of it in a 10 000 m² frame
    view = in_view([corner], HEADER)
    assert view.ignored == [corner] and view.scored == []
    board = Scoreboard()
    board.add_frame([], view)
    board.add_frame([_det(47.0, 47.0, ObjectClass.PARKING_LOT)], view)
    s = board.summary()["classes"]["parking_lot"]
    assert (s["tp"], s["fp"], s["fn"]) == (0, 0, 0)


def test_a_car_under_a_tree_crown_is_dont_care_and_a_visible_one_is_scored():
    hidden = _box(ObjectClass.CAR, 0.0, 0.0, 4.5, 1.8)
    seen = _box(ObjectClass.CAR, 20.0, 0.0, 24.5, 1.8)
    crown = _box(ObjectClass.TREE_VEGETATION, -1.0, -2.0, 4.0, 3.0)  # covers most of the first car
    view = in_view([hidden, seen, crown], HEADER)
    assert hidden in view.ignored and seen in view.scored
    board = Scoreboard()
    board.add_frame([], view)
    assert board.summary()["classes"]["car"]["fn"] == 1
