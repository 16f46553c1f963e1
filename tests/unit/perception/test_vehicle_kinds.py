"""Car or van/truck by the roof (:mod:`vehicle_kinds`) on painted streets: a van's long roof ends at
its windscreen; a car's cabin roof is short; a long plain box whose end is its own shadow is no van."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from services.perception.backends.canvas import Canvas, make_canvas
from services.perception.backends.classical import ClassicalDetector
from services.perception.backends.vehicle_kinds import KindParams, roof_runs
from services.perception.backends.vehicles import VehicleBoxes
from shared.schemas.vocab import ObjectClass
from shared.settings import PerceptionWorkerSettings
from tests.unit.perception.painted import ASPHALT, PAVEMENT, Scene

WHITE, RED, SILVER, YELLOW = (228, 228, 224), (186, 30, 32), (170, 172, 178), (220, 190, 45)


@pytest.fixture(scope="module")
def detector():
    d = ClassicalDetector(PerceptionWorkerSettings())
    d.warmup()
    return d


def _street() -> Scene:
    s = Scene()
    s.rect(0, 0, 140, 8.0, ASPHALT)
    for side in (-1, 1):
        s.rect(0, side * 5.0, 140, 2.0, PAVEMENT)
    return s


def _labels_at(detector, s: Scene, where: list[tuple[float, float]]) -> list[ObjectClass | None]:
    """The vehicle label found at each painted centre (None: nothing within 1.5 m)."""
    dets = [
        d
        for d in detector.detect([s.frame()], [s.header], [])[0]
        if d.label in (ObjectClass.CAR, ObjectClass.VAN_TRUCK)
    ]
    out: list[ObjectClass | None] = []
    for x, y in where:
        near = [
            d
            for d in dets
            if math.hypot((d.box_px[0] + d.box_px[2]) / 2 - x, (d.box_px[1] + d.box_px[3]) / 2 - y) <= 1.5 * s.ppm
        ]
        out.append(near[0].label if near else None)
    return out


def test_vans_are_named_by_their_long_roof_and_cars_stay_cars(detector):
    s = _street()
    vans = [
        s.van(x, 2.9, c, front=f)
        for x, c, f in ((-30.0, WHITE, 1), (-10.0, RED, -1), (10.0, SILVER, 1), (30.0, YELLOW, -1))
    ]
    cars = [s.car(x, 2.9, c) for x, c in ((-20.0, WHITE), (0.0, RED), (20.0, SILVER))]
    found = _labels_at(detector, s, vans + cars)
    assert found[:4] == [ObjectClass.VAN_TRUCK] * 4
    assert found[4:] == [ObjectClass.CAR] * 3


def test_a_long_windowless_box_ending_in_its_own_shadow_is_no_van(detector):
    s = _street()
    boxes = [s.box(x, 2.9, c) for x, c in ((-24.0, WHITE), (-8.0, SILVER), (8.0, YELLOW), (24.0, RED))]
    assert ObjectClass.VAN_TRUCK not in _labels_at(detector, s, boxes)


def _cast_shadow(s: Scene, y_from: float, light: tuple[float, float, float]) -> None:
    """A building's shadow over everything beyond ``y_from`` (scene metres across the street, the
    street along x): each channel keeps ``light`` of itself (sky-lit, a little blue)."""
    _, row = s._px(0.0, y_from)
    s.img[round(row) :] *= np.asarray(light, np.float32)


def _lit_half_box(s: Scene, canvas: Canvas, x: float, y: float, length: float, width: float) -> VehicleBoxes:
    """The box the fit gives a vehicle cut by a shadow along its length: its lit part only."""
    to_canvas = cv2.invertAffineTransform(canvas.to_frame)
    cx, cy = to_canvas @ np.array([*s._px(x, y), 1.0])
    # the street runs along the frame's x; the canvas may turn it a quarter
    horizontal = abs(to_canvas[0, 0]) >= abs(to_canvas[1, 0])
    one = np.ones(1)
    return VehicleBoxes(
        cx * one,
        cy * one,
        one * length / canvas.gsd,
        one * width / canvas.gsd,
        np.array([horizontal]),
        [ObjectClass.CAR],
        one,
    )


@pytest.mark.parametrize("colour", [WHITE, SILVER, YELLOW])
def test_a_van_half_in_a_buildings_shadow_has_a_vans_roof(colour):
    """The shadow runs along the van: its lit half is a metre wide, narrower than any vehicle (the
    box the fit gives it in a summer frame), and the shaded half is the same paint at about a third
    of its light, so the roof read across spans both; without the shaded paint it is a path's width."""
    s = _street()
    s.van(0.0, 2.9, colour)
    _cast_shadow(s, 2.9, (0.36, 0.37, 0.42))
    frame = s.frame()
    canvas = make_canvas(frame, gsd=2.0 * s.altitude / s.size)
    boxes = _lit_half_box(s, canvas, 0.0, 2.45, 4.4, 1.0)
    ground = np.array([PAVEMENT], np.float64)
    p = KindParams()
    roofs = roof_runs(frame, canvas, boxes, p, ground)
    assert roofs.width[0] >= 1.8
    assert roofs.van_roof(p).tolist() == [True]
    lit_only = replace(p, body_shade=(1.0, 0.0))
    assert roof_runs(frame, canvas, boxes, lit_only, ground).width[0] < p.min_roof_width_m


def test_a_car_half_in_a_buildings_shadow_has_no_vans_roof():
    s = _street()
    s.car(0.0, 2.9, WHITE)
    _cast_shadow(s, 2.9, (0.36, 0.37, 0.42))
    frame = s.frame()
    canvas = make_canvas(frame, gsd=2.0 * s.altitude / s.size)
    boxes = _lit_half_box(s, canvas, 0.0, 2.45, 4.4, 1.0)
    roofs = roof_runs(frame, canvas, boxes, KindParams(), np.array([PAVEMENT], np.float64))
    assert roofs.van_roof(KindParams()).tolist() == [False]


def test_shaded_pale_ground_beside_a_narrow_roof_does_not_widen_it():
    """A pale strip a metre wide (a kerb, a low wall) beside a pavement in a building's shadow: the
    shaded pavement is as grey as shaded paint, but it runs on past any vehicle's width."""
    s = _street()
    s.rect(0.0, 3.5, 6.0, 1.0, WHITE)
    s.rect(0.0, 9.0, 12.0, 10.0, PAVEMENT)
    _cast_shadow(s, 4.0, (0.4, 0.4, 0.44))
    frame = s.frame()
    canvas = make_canvas(frame, gsd=2.0 * s.altitude / s.size)
    boxes = _lit_half_box(s, canvas, 0.0, 3.5, 4.4, 1.0)
    roofs = roof_runs(frame, canvas, boxes, KindParams(), np.array([PAVEMENT], np.float64))
    assert roofs.width[0] < KindParams().min_roof_width_m


def test_a_crossing_stripe_is_not_widened_to_the_next_one():
    """The asphalt between two stripes of a crossing keeps about a third of the stripes' white in
    every channel, as paint in shade would, but past it is more of the same white: no shade ends
    at the same lit paint. (The ground reference over a crossing mixes stripes and asphalt.)"""
    s = _street()
    for y in (1.0, 2.6):
        s.rect(0.0, y, 4.0, 0.6, WHITE)
    frame = s.frame()
    canvas = make_canvas(frame, gsd=2.0 * s.altitude / s.size)
    boxes = _lit_half_box(s, canvas, 0.0, 1.0, 4.0, 0.6)
    roofs = roof_runs(frame, canvas, boxes, KindParams(), np.array([PAVEMENT], np.float64))
    assert roofs.width[0] < KindParams().min_roof_width_m
