"""Car or van/truck by the roof (:mod:`vehicle_kinds`) on painted streets: a van's long roof ends at
its windscreen; a car's cabin roof is short; a long plain box whose end is its own shadow is no van."""

from __future__ import annotations

import math

import pytest

from services.perception.backends.classical import ClassicalDetector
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
