"""Blobs → detections: the ARCHITECTURE §3 projection, sizes and heading."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.perception.projection import Blob, FrameGeometry, to_detection, upscale_points
from shared.geometry import Pose4D, world_to_image
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import ObjectClass


def _header(yaw=0.3, alt=50.0, n=512):
    return ObservationHeader(
        episode_id="e", step=0, pose=(120.0, -40.0, 12.0 + alt, yaw), ground_level=12.0, image_size=n
    )


def _rect_blob(c0, r0, c1, r1):
    contour = np.array([[c0, r0], [c1, r0], [c1, r1], [c0, r1]], dtype=np.float64)
    area = (c1 - c0 + 1) * (r1 - r0 + 1)
    return Blob(ObjectClass.CAR, 0.9, contour, ((c0 + c1) / 2, (r0 + r1) / 2), area)


@pytest.mark.parametrize("yaw", [0.0, 0.3, math.pi / 2, -2.5])
def test_centroid_round_trips_through_world_to_image(yaw):
    h = _header(yaw)
    det = to_detection(_rect_blob(300, 100, 322, 108), FrameGeometry.of(h))
    assert det is not None
    r, c = world_to_image(det.centroid.x, det.centroid.y, Pose4D(*h.pose), h.ground_level, h.image_size)
    assert (float(c), float(r)) == pytest.approx((311.0, 104.0), abs=1e-9)


def test_frame_centre_is_the_drone_position():
    h = _header()
    det = to_detection(_rect_blob(250, 250, 261, 261), FrameGeometry.of(h))
    assert det is not None
    assert (det.centroid.x, det.centroid.y) == pytest.approx((120.0, -40.0), abs=1e-9)


def test_size_area_and_heading_in_metres():
    h = _header(yaw=math.pi / 2)  # north up: image columns run east
    geom = FrameGeometry.of(h)
    det = to_detection(_rect_blob(100, 200, 122, 208), geom)  # 23 × 9 pixels, long side along columns
    assert det is not None
    g = geom.gsd
    assert det.length_m == pytest.approx(23 * g, rel=1e-6)
    assert det.width_m == pytest.approx(9 * g, rel=1e-6)
    assert det.area_m2 == pytest.approx(23 * 9 * g * g, rel=1e-6)
    assert abs(math.sin(det.heading_rad)) == pytest.approx(0.0, abs=1e-6)  # east–west
    assert det.box_px == [99.5, 199.5, 122.5, 208.5]
    assert len(det.world_polygon) == 4


def test_degenerate_contours_are_dropped():
    line = Blob(ObjectClass.ROAD, 0.5, np.array([[1.0, 1.0], [5.0, 1.0]]), (3.0, 1.0), 5.0)
    assert to_detection(line, FrameGeometry.of(_header())) is None


def test_upscaled_points_are_pixel_centres():
    assert upscale_points(np.array([[0, 0], [1, 2]]), 4).tolist() == [[1.5, 1.5], [5.5, 9.5]]
