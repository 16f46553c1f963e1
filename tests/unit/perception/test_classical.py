"""The classical backend on self-contained synthetic frames (the simulator's worlds: see the eval test)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from services.perception.detector import create_detector
from services.perception.evaluation import Scoreboard, TruthObject, in_view
from services.perception.synthetic import make_frame
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import ObjectClass
from shared.settings import PerceptionWorkerSettings


@pytest.fixture(scope="module")
def detector():
    d = create_detector(PerceptionWorkerSettings())
    d.warmup()
    return d


def _score(detector, seeds, **kw):
    board = Scoreboard()
    for seed in seeds:
        s = make_frame(seed, **kw)
        truth = [TruthObject(t.label, t.centroid, t.length_m, (), t.color) for t in s.truth]
        board.add_frame(detector.detect([s.frame], [s.header], [])[0], in_view(truth, s.header))
    return board.summary()["classes"]


def test_cars_are_found_where_they_are_with_their_colour(detector):
    cars = _score(detector, range(4))["car"]
    assert cars["precision"] >= 0.9
    assert cars["recall"] >= 0.35
    assert cars["color_accuracy"] >= 0.9
    assert cars["median_error_m"] <= 0.5


def test_other_altitudes_work_too(detector):
    cars = _score(detector, range(2), altitude=80.0)["car"]
    assert cars["tp"] > 0 and cars["precision"] >= 0.8


def test_deterministic_and_well_formed(detector):
    s = make_frame(7)
    a = detector.detect([s.frame], [s.header], [])[0]
    b = detector.detect([s.frame.copy()], [s.header], [])[0]
    assert [d.model_dump() for d in a] == [d.model_dump() for d in b]
    assert {d.label for d in a} >= {ObjectClass.CAR, ObjectClass.BUILDING}
    for d in a:
        assert len(d.world_polygon) >= 3 and d.length_m >= d.width_m > 0 and d.area_m2 > 0
        assert math.isclose(float(np.linalg.norm(d.embedding)), 1.0, rel_tol=1e-3)
        assert -math.pi / 2 <= d.heading_rad < math.pi / 2


def test_labels_select_classes_and_name_the_phrase(detector):
    s = make_frame(2)
    dets = detector.detect([s.frame], [s.header], ["white car"])[0]
    assert dets and all(d.label is ObjectClass.CAR and d.phrase == "white car" for d in dets)
    assert detector.detect([s.frame], [s.header], ["xyzzy"]) == [[]]


def test_an_empty_surface_has_no_vehicles(detector):
    frame = np.full((512, 512, 3), 90, dtype=np.uint8)
    frame = np.clip(frame + np.random.default_rng(0).normal(0, 3, frame.shape), 0, 255).astype(np.uint8)
    header = ObservationHeader(episode_id="e", step=0, pose=(0.0, 0.0, 50.0, 0.0), ground_level=0.0, image_size=512)
    dets = detector.detect([frame], [header], [])[0]
    assert not [d for d in dets if d.label in (ObjectClass.CAR, ObjectClass.VAN_TRUCK)]


def test_embeddings_separate_colours_and_match_the_same_car(detector):
    s = make_frame(3)
    # the painted frame is darker than the tuned light, and what the light normalisation lets the
    # detector find there is not this test's subject: the embeddings of the same pixels are
    light, detector.light = detector.light, dataclasses.replace(detector.light, enabled=False)
    try:
        cars = [d for d in detector.detect([s.frame], [s.header], [])[0] if d.label is ObjectClass.CAR]
        again = detector.detect([s.frame[:, ::-1].copy()], [s.header], [])[0]  # mirrored: same cars, new pixels
    finally:
        detector.light = light
    assert cars and again
    same = [max(float(np.dot(c.embedding, o.embedding)) for o in again) for c in cars]
    assert min(same) > 0.9
    by_colour = {}
    for c in cars:
        by_colour.setdefault(c.color, c)
    if len(by_colour) >= 2:
        a, b = list(by_colour.values())[:2]
        assert float(np.dot(a.embedding, b.embedding)) < min(same)


def test_detections_built_without_validation_are_valid_messages(detector):
    """The backend builds detections with model_construct; every one must pass full validation."""
    from shared.schemas.detection import Detection, DetectionBatch

    s = make_frame(5)
    dets = detector.detect([s.frame], [s.header], [])[0]
    assert dets
    for d in dets:
        again = Detection.model_validate(d.model_dump())
        assert again == d
    batch = DetectionBatch(
        episode_id="e", step=0, pose=s.header.pose, ground_level=s.header.ground_level, image_size=512, detections=dets
    )
    assert DetectionBatch.from_bytes(batch.to_bytes()).detections == dets


def test_a_rotated_view_gives_the_same_objects(detector):
    """The canvas turns the street grid upright: a view turned by 30° finds the same things."""
    import cv2

    s = make_frame(4)
    rot = cv2.getRotationMatrix2D((255.5, 255.5), 30.0, 1.0)
    turned = cv2.warpAffine(s.frame, rot, (512, 512), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    a = [d for d in detector.detect([s.frame], [s.header], ["car"])[0]]
    b = [d for d in detector.detect([turned], [s.header], ["car"])[0]]
    assert a and abs(len(a) - len(b)) <= max(2, len(a) // 4)


def test_the_timing_tool_reports_speed_per_stage(capsys):
    import json

    from services.perception.backends import timing

    assert timing.main(["--frames", "2", "--repeat", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == 2 and report["frames_per_s_cpu"] > 0
    assert set(report["stage_cpu_ms"]) >= {"canvas", "roofs", "vehicles", "detections"}
    assert set(report["stage_frames_per_s_cpu"]) == set(report["stage_cpu_ms"])
    assert report["opencv_threads"] == 1 and len(report["load_average_1_5_15"]) == 3
    assert timing.main(["--world", "/nonexistent"]) == 1
