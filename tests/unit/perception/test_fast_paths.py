"""The classical backend's shared and vectorised paths give the numbers of the plain forms they replace."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.perception.backends import buildings
from services.perception.backends.boxes import BoxSums
from services.perception.backends.buildings import RoofParams, _adjacent, _merge_facets, _outermost
from services.perception.backends.canvas import block_extremes
from services.perception.backends.masks import component_areas, extent, nonzero
from services.perception.backends.regions import _contour_areas
from services.perception.backends.vehicles import VehicleBoxes, _at_least_both, _both_sides
from shared.schemas.vocab import ObjectClass


@pytest.fixture
def image() -> np.ndarray:
    return np.random.default_rng(7).random((41, 53)).astype(np.float32) * 255


def test_framed_equals_five_box_means(image: np.ndarray) -> None:
    sums = BoxSums(image)
    rng = np.random.default_rng(1)
    x0 = rng.uniform(-5, 50, 200)
    y0 = rng.uniform(-5, 40, 200)
    x1, y1 = x0 + rng.uniform(0, 12, 200), y0 + rng.uniform(0, 6, 200)
    m = 2.3
    got = sums.framed(x0, y0, x1, y1, m)
    assert np.array_equal(got.inside, sums.mean(x0, y0, x1, y1))
    assert np.array_equal(got.end_lo, sums.mean(x0 - m, y0, x0, y1))
    assert np.array_equal(got.end_hi, sums.mean(x1, y0, x1 + m, y1))
    assert np.array_equal(got.side_lo, sums.mean(x0, y0 - m, x1, y0))
    assert np.array_equal(got.side_hi, sums.mean(x0, y1, x1, y1 + m))


def test_transposed_sums_are_the_sums_of_the_transpose(image: np.ndarray) -> None:
    rng = np.random.default_rng(2)
    x0, y0 = rng.uniform(-3, 40, 50), rng.uniform(-3, 50, 50)
    x1, y1 = x0 + rng.uniform(0, 10, 50), y0 + rng.uniform(0, 10, 50)
    got = BoxSums(image).transposed().mean(x0, y0, x1, y1)
    assert got == pytest.approx(BoxSums(np.ascontiguousarray(image.T)).mean(x0, y0, x1, y1), rel=1e-9, abs=1e-6)


@pytest.mark.parametrize("k", [2, 3, 4])
def test_block_extremes_are_block_minima_and_maxima(k: int) -> None:
    m = 23
    crop = np.random.default_rng(k).integers(0, 256, (m * k, m * k, 3), dtype=np.uint8)
    lo, hi = block_extremes(crop, k)
    blocks = crop.reshape(m, k, m, k, 3)
    assert np.array_equal(lo, blocks.min(axis=(1, 3)))
    assert np.array_equal(hi, blocks.max(axis=(1, 3)))
    # and what the full-resolution erosion read at the block centres gave
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    assert np.array_equal(lo, cv2.erode(crop, kernel)[k // 2 :: k, k // 2 :: k])


@pytest.mark.parametrize("axis", [0, 1])
def test_both_sides_is_roll_both_ways(image: np.ndarray, axis: int) -> None:
    want = np.roll(image, 3, axis=axis) + np.roll(image, -3, axis=axis)
    assert np.array_equal(_both_sides(image, 3, axis), want)


def test_all_corners_match_corners() -> None:
    b = VehicleBoxes(
        cx=np.array([10.0, 20.5]),
        cy=np.array([5.0, 7.0]),
        length=np.array([12.0, 11.0]),
        width=np.array([5.0, 4.0]),
        horizontal=np.array([True, False]),
        label=[ObjectClass.CAR, ObjectClass.CAR],
        score=np.array([0.9, 0.8]),
    )
    assert b.all_corners()[1].tolist() == [[18.5, 1.5], [22.5, 1.5], [22.5, 12.5], [18.5, 12.5]]
    assert np.array_equal(b.corners(0), b.all_corners()[0])


def test_facets_merge_while_the_union_is_house_shaped() -> None:
    # patches 1 and 2 side by side make a 10 × 8 m house; patch 3 beside them would make a terrace band
    x0, y0 = np.array([0.0, 0.0, 10.0, 20.0]), np.zeros(4)
    x1, y1 = np.array([1.0, 10.0, 20.0, 30.0]), np.array([1.0, 16.0, 16.0, 16.0])
    area = np.array([1.0, 160.0, 160.0, 160.0])
    pairs = np.array([[1, 2, 30], [2, 3, 20]])
    roots = _merge_facets(pairs, x0, y0, x1, y1, area, 0.5, RoofParams())
    assert roots.tolist() == [0, 1, 1, 3]
    assert (x1[1], area[1]) == (20.0, 320.0)


def test_outermost_drops_boxes_inside_kept_ones_only() -> None:
    # box 1 lies in box 0 (dropped); box 2 lies in box 1 only, which is not kept, so box 2 stays
    x0, y0 = np.array([0.0, 8.0, 9.5]), np.array([0.0, 0.0, 0.0])
    x1, y1 = np.array([10.0, 12.0, 12.0]), np.array([10.0, 4.0, 4.0])
    cx, cy = np.array([5.0, 9.0, 11.0]), np.array([5.0, 2.0, 2.0])
    assert _outermost(cx, cy, x0, y0, x1, y1).tolist() == [0, 2]


def test_contour_areas_are_the_moments_areas() -> None:
    rng = np.random.default_rng(0)
    mask = (rng.random((120, 120)) > 0.55).astype(np.uint8)
    mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)), dtype=np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    assert len(contours) > 5
    want = [cv2.moments(c)["m00"] for c in contours]
    assert _contour_areas(contours) == pytest.approx(want, abs=1e-9)


def test_adjacent_pairs_dense_and_sorted_counts_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    labels = np.zeros((30, 30), np.int32)
    labels[2:10, 2:10], labels[2:10, 12:20], labels[12:25, 2:20] = 1, 2, 3
    alive = np.ones(4, np.bool_)
    dense = _adjacent(labels, alive, 5)
    monkeypatch.setattr(buildings, "_DENSE_PAIRS", 0)
    assert np.array_equal(dense, _adjacent(labels, alive, 5))
    assert {(int(a), int(b)) for a, b, _ in dense} == {(1, 2), (1, 3), (2, 3)}


def test_component_areas_are_the_opencv_statistics() -> None:
    rng = np.random.default_rng(5)
    mask = (rng.random((90, 70)) > 0.5).astype(np.uint8)
    labels, count = component_areas(mask)
    n, want_labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    assert np.array_equal(labels, want_labels) and np.array_equal(count, stats[:, 4]) and len(count) == n


def testextent_is_the_bounding_box_side() -> None:
    lab = np.array([1, 1, 1, 3, 3])
    xs = np.array([4, 9, 6, 2, 2])
    assert extent(lab, xs, 4).tolist() == [0.0, 6.0, 0.0, 1.0]


@pytest.mark.parametrize("fill", [0.0, 0.05, 0.6])
def test_nonzero_is_numpys(fill: float) -> None:
    mask = np.random.default_rng(9).random((37, 41)) < fill
    for m in (mask, mask.astype(np.uint8)):
        rows, cols = nonzero(m)
        want = np.nonzero(m)
        assert np.array_equal(rows, want[0]) and np.array_equal(cols, want[1])


def test_seed_thresholds_include_the_bounds(image: np.ndarray) -> None:
    a = np.round(image / 10).astype(np.float32)  # many values exactly on the bound
    b = np.round(image.T.copy().T / 7).astype(np.float32)
    rows, cols = _at_least_both(a, 13.0, b, 20.0)
    want = np.nonzero((a >= 13.0) & (b >= 20.0))
    assert len(rows) and np.array_equal(rows, want[0]) and np.array_equal(cols, want[1])
