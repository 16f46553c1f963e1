"""Property tests for the world↔pixel and image↔world geometry (ARCHITECTURE §3)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from shared import geometry as g

coords = st.floats(min_value=-2000, max_value=2000, allow_nan=False)
yaws = st.floats(min_value=-4 * math.pi, max_value=4 * math.pi, allow_nan=False)
alts = st.floats(min_value=10, max_value=150, allow_nan=False)
sizes = st.sampled_from([64, 224, 500, 512, 1024])
ppms = st.sampled_from([0.5, 1.0, 1.171, 5.0, 10.0])
bounds = g.Bounds(-2100.0, -2100.0, 2100.0, 2100.0)


@given(coords, coords, ppms)
def test_world_pixel_world_round_trip(x, y, ppm):
    col, row = g.world_to_pixel(x, y, bounds, ppm)
    back = g.pixel_to_world(col, row, bounds, ppm)
    assert abs(back.x - x) <= 0.5 / ppm + 1e-9
    assert abs(back.y - y) <= 0.5 / ppm + 1e-9


def test_pixel_origin_is_top_left():
    b = g.Bounds(10.0, 20.0, 110.0, 220.0)
    assert g.world_to_pixel(10.0, 220.0, b, 2.0) == (0, 0)
    assert g.world_to_pixel(110.0, 20.0, b, 2.0) == (200, 400)  # x east → col, y south → row


@given(coords, coords, alts, yaws)
def test_footprint_is_square_of_side_2h_with_front_ahead(x, y, h, yaw):
    pose = g.Pose4D(x, y, 5.0 + h, yaw)
    fl, fr, br, bl = g.footprint(pose, 5.0)
    for a, b in ((fl, fr), (fr, br), (br, bl), (bl, fl)):
        assert math.isclose(g.distance(a, b), 2 * h, rel_tol=1e-9)
    assert math.isclose(g.polygon_area([fl, fr, br, bl]), 4 * h * h, rel_tol=1e-9)
    mid_front = ((fl.x + fr.x) / 2, (fl.y + fr.y) / 2)
    assert math.isclose(g.distance(mid_front, (x, y)), h, rel_tol=1e-9)
    assert math.isclose(g.bearing((x, y), mid_front), g.wrap_angle(yaw), abs_tol=1e-6) or math.isclose(
        abs(g.wrap_angle(g.bearing((x, y), mid_front) - yaw)), 0.0, abs_tol=1e-6
    )


@given(coords, coords, alts, yaws, sizes)
def test_image_centre_projects_to_the_pose(x, y, h, yaw, n):
    pose = g.Pose4D(x, y, h, yaw)
    c = (n - 1) / 2
    wx, wy = g.image_to_world(c, c, pose, 0.0, n)
    assert math.isclose(float(wx), x, abs_tol=1e-6)
    assert math.isclose(float(wy), y, abs_tol=1e-6)


@given(coords, coords, alts, yaws, sizes, st.integers(0, 10_000))
def test_top_of_image_lies_ahead_for_any_yaw(x, y, h, yaw, n, col_seed):
    pose = g.Pose4D(x, y, h, yaw)
    col = col_seed % n
    wx, wy = g.image_to_world(0, col, pose, 0.0, n)
    (fx, fy), (lx, ly) = g.front_left(yaw)
    ahead = (float(wx) - x) * fx + (float(wy) - y) * fy
    assert ahead > 0.9 * h
    left = (float(wx) - x) * lx + (float(wy) - y) * ly
    # column 0 is on the UAV's left, the last column on its right
    assert (left > 0) == (col < (n - 1) / 2) or abs(left) < 1e-6 * max(1.0, h)


@given(coords, coords, alts, yaws, sizes, st.floats(0, 1), st.floats(0, 1))
def test_image_world_round_trip(x, y, h, yaw, n, fr, fc):
    pose = g.Pose4D(x, y, h + 3.0, yaw)
    r, c = fr * (n - 1), fc * (n - 1)
    wx, wy = g.image_to_world(r, c, pose, 3.0, n)
    r2, c2 = g.world_to_image(wx, wy, pose, 3.0, n)
    assert math.isclose(float(r2), r, abs_tol=1e-6)
    assert math.isclose(float(c2), c, abs_tol=1e-6)


@settings(max_examples=50)
@given(st.floats(-100, 100), st.floats(-100, 100), alts, yaws)
def test_crop_affine_matches_the_projection(x, y, h, yaw):
    """The affine used to render a frame maps raster pixels exactly where image_to_world says."""
    ppm, n = 5.0, 256
    b = g.Bounds(-300.0, -300.0, 300.0, 300.0)
    pose = g.Pose4D(x, y, h, yaw)
    m = g.crop_affine(pose, 0.0, n, b, ppm)
    for r, c in ((0, 0), (n - 1, 0), (17, 200), (n - 1, n - 1)):
        wx, wy = g.image_to_world(r, c, pose, 0.0, n)
        col = (float(wx) - b.x_min) * ppm
        row = (b.y_max - float(wy)) * ppm
        cc, rr = m @ np.array([col, row, 1.0])
        assert math.isclose(cc, c, abs_tol=1e-6) and math.isclose(rr, r, abs_tol=1e-6)


def test_compass8_bins():
    assert g.compass8(1, 0) == "east"
    assert g.compass8(0, 1) == "north"
    assert g.compass8(-1, -1) == "southwest"
    assert g.compass8(1, -0.3) == "east"
    assert g.compass8(0.3, -1) == "south"
    assert g.compass_bearing_deg((0, 0), (0, 10)) == 0.0
    assert g.compass_bearing_deg((0, 0), (10, 0)) == 90.0


def test_polygon_centroid_and_area():
    sq = [(0, 0), (4, 0), (4, 2), (0, 2)]
    assert g.polygon_area(sq) == 8.0
    assert g.polygon_centroid(sq) == (2.0, 1.0)
