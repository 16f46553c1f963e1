"""Roofs of the classical backend on painted terraces and gardens."""

from __future__ import annotations

import math

import pytest

from services.perception.backends.classical import ClassicalDetector
from shared.schemas.vocab import ObjectClass
from shared.settings import PerceptionWorkerSettings
from tests.unit.perception.painted import ASPHALT, PAVEMENT, Scene

ROOFS = [(128, 82, 60), (160, 72, 52), (112, 114, 118), (186, 166, 128), (48, 48, 52)]


@pytest.fixture(scope="module")
def detector():
    d = ClassicalDetector(PerceptionWorkerSettings())
    d.warmup()
    return d


def _buildings(detector, scene):
    dets = detector.detect([scene.frame()], [scene.header], [])[0]
    return [d for d in dets if d.label is ObjectClass.BUILDING]


def _centre(d):
    x0, y0, x1, y1 = d.box_px
    return (x0 + x1) / 2.0, (y0 + y1) / 2.0


def _found(dets, truth, tol_px):
    used, hits = set(), 0
    for tx, ty in truth:
        cands = [(math.hypot(_centre(d)[0] - tx, _centre(d)[1] - ty), i) for i, d in enumerate(dets) if i not in used]
        cands = [c for c in cands if c[0] <= tol_px]
        if cands:
            used.add(min(cands)[1])
            hits += 1
    return hits


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_a_terrace_of_touching_houses_comes_out_one_roof_per_house(detector, angle):
    s = Scene(angle_deg=angle)
    s.rect(0, -14, 140, 7.0, ASPHALT)
    s.rect(0, -9.5, 140, 2.0, PAVEMENT)
    houses = [s.house(-20.0 + 7.0 * k, 0.0, 7.0, 9.0, ROOFS[k % len(ROOFS)]) for k in range(6)]
    dets = _buildings(detector, s)
    assert _found(dets, houses, 1.5 * s.ppm) >= 5  # one per house, centred (one pair may merge)
    big = [d for d in dets if d.area_m2 > 20.0]
    assert len(big) <= 7
    assert all(d.length_m < 13.0 for d in big)


def test_a_grey_pitched_roof_is_a_roof_and_a_shed_in_a_garden_too(detector):
    s = Scene()
    grey = s.house(0.0, 0.0, 8.0, 9.0, (112, 114, 118))
    s.rect(0.0, 14.0, 2.4, 2.0, (104, 106, 110))  # a shed on the lawn behind it
    s.rect(0.5, 15.3, 2.4, 1.0, (48, 66, 34))  # its shadow
    shed = s._px(0.0, 14.0)
    dets = _buildings(detector, s)
    assert _found(dets, [grey], 1.5 * s.ppm) == 1
    assert _found(dets, [shed], 1.0 * s.ppm) == 1


def test_paving_is_not_a_roof(detector):
    s = Scene()
    s.rect(0, 0, 3.0, 6.0, (150, 140, 124))  # a driveway in a lawn
    s.rect(12, 0, 8.0, 2.5, (158, 150, 136))  # a patio
    assert not [d for d in _buildings(detector, s) if d.area_m2 > 10.0]


def test_dark_saturated_shade_is_not_a_roof_but_a_lit_roof_of_its_colour_is(detector):
    """A patch in deep blue shade is saturated, as a roofing colour is, but too dark to tell one."""
    s = Scene()
    s.rect(0, 0, 140, 14.0, PAVEMENT)
    for x in (-24.0, -8.0):
        s.rect(x, 0.0, 5.0, 4.0, (26, 32, 52))  # a tree's shadow under a blue sky
    lit = [s.house(x, 0.0, 7.0, 6.0, (160, 72, 52)) for x in (10.0, 26.0)]
    dets = _buildings(detector, s)
    assert _found(dets, lit, 1.5 * s.ppm) == 2
    assert len(dets) == 2
