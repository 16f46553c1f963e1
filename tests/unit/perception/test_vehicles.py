"""Vehicles of the classical backend on painted streets and lots (positions, sizes, false alarms)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.perception.backends.classical import ClassicalDetector
from shared.schemas.vocab import Color, ObjectClass
from shared.settings import PerceptionWorkerSettings
from tests.unit.perception.painted import ASPHALT, LOT, PAVEMENT, Scene

COLOURS = [(230, 230, 226), (188, 32, 32), (104, 106, 110), (30, 30, 34), (32, 70, 172), (170, 172, 178)]


@pytest.fixture(scope="module")
def detector():
    d = ClassicalDetector(PerceptionWorkerSettings())
    d.warmup()
    return d


def _street(angle: float = 0.0) -> tuple[Scene, list[tuple[float, float]]]:
    s = Scene(angle_deg=angle)
    s.rect(0, 0, 140, 8.0, ASPHALT)
    for side in (-1, 1):
        s.rect(0, side * 5.0, 140, 2.0, PAVEMENT)
    cars = [s.car(x, 2.9, COLOURS[k % len(COLOURS)]) for k, x in enumerate(np.arange(-33.0, 34.0, 6.0))]
    cars += [s.car(x, -1.5, COLOURS[(k + 2) % len(COLOURS)]) for k, x in enumerate((-20.0, 4.0, 25.0))]  # moving
    return s, cars


def _vehicles(dets):
    return [d for d in dets if d.label in (ObjectClass.CAR, ObjectClass.VAN_TRUCK)]


def _centre(d) -> tuple[float, float]:
    x0, y0, x1, y1 = d.box_px
    return (x0 + x1) / 2.0, (y0 + y1) / 2.0


def _matched(dets, truth, tol_px: float) -> int:
    used: set[int] = set()
    hits = 0
    for tx, ty in truth:
        best = None
        for i, d in enumerate(dets):
            cx, cy = _centre(d)
            dist = math.hypot(cx - tx, cy - ty)
            if i not in used and dist <= tol_px and (best is None or dist < best[0]):
                best = (dist, i)
        if best is not None:
            used.add(best[1])
            hits += 1
    return hits


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_kerbside_and_moving_cars_are_found_where_they_are(detector, angle):
    scene, cars = _street(angle)
    dets = _vehicles(detector.detect([scene.frame()], [scene.header], [])[0])
    ppm = scene.ppm
    assert _matched(dets, cars, 1.0 * ppm) >= 0.8 * len(cars)
    assert len(dets) <= len(cars) + 1  # no pavement strips, no duplicates
    cars_ok = [d for d in dets if d.label is ObjectClass.CAR and 3.0 <= d.length_m <= 5.6 and d.width_m <= 2.6]
    assert len(cars_ok) >= 0.8 * len(dets)


def test_parked_rows_in_a_lot_come_apart(detector):
    s = Scene()
    s.rect(0, 0, 60, 20, LOT)
    rng = np.random.default_rng(5)
    cars = []
    for x in np.arange(-24.7, 25.0, 2.6):
        s.rect(x - 1.3, -2.5, 0.12, 5.0, (226, 226, 214))  # bay line
        if rng.random() < 0.75:
            cars.append(
                s.car(x + rng.uniform(-0.15, 0.15), -2.5, COLOURS[int(rng.integers(len(COLOURS)))], across=True)
            )
    dets = _vehicles(detector.detect([s.frame()], [s.header], [])[0])
    assert _matched(dets, cars, 1.0 * s.ppm) >= 0.6 * len(cars)
    assert len(dets) <= len(cars) + 1


def test_featureless_pale_patches_are_not_vehicles(detector):
    s = Scene()
    s.rect(0, 0, 140, 8.0, ASPHALT)
    for x in (-20.0, 0.0, 20.0):
        s.rect(x, 0.0, 4.5, 1.9, PAVEMENT)  # a slab of paving the size of a car, no glass
    assert not _vehicles(detector.detect([s.frame()], [s.header], [])[0])


def test_colours_and_sizes_of_a_white_and_a_red_car(detector):
    s = Scene()
    s.rect(0, 0, 140, 8.0, ASPHALT)
    s.car(-10.0, 0.0, (228, 228, 224))
    s.car(10.0, 0.0, (186, 30, 32))
    dets = sorted(_vehicles(detector.detect([s.frame()], [s.header], [])[0]), key=lambda d: _centre(d)[0])
    assert [d.color for d in dets] == [Color.WHITE, Color.RED]
    for d in dets:
        assert d.length_m == pytest.approx(4.5, abs=0.8)
        assert math.isclose(abs(d.heading_rad), math.pi / 2, abs_tol=0.1) or abs(d.heading_rad) < 0.1
