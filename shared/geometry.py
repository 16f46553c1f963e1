"""World geometry shared by every service (ARCHITECTURE §3).

World frame: x = east, y = north, metres; yaw in radians, 0 = east, counter-clockwise positive
(π/2 = north); z is absolute and altitude = z − ground level.

Map pixels (the SCM and the orthophoto raster) use the paper's transform with origin at the
top-left corner (x_min, y_max) and scale ``s`` pixels per metre::

    col = round((x − x_min)·s)        row = round((y_max − y)·s)

The nadir camera sees a square of side 2·h (h = altitude) whose image top is the heading. A pixel
(r, c) of an N×N frame maps to the ground point::

    o_r = −1 + (2r+1)/N,  o_c = −1 + (2c+1)/N
    world = p − o_r·h·front − o_c·h·left,  front = (cos yaw, sin yaw), left = (−sin yaw, cos yaw)

The reference implementation's scene graph mirrors this east–west and halves it; the functions here
are the only place the formula lives, and the renderer and perception both call them so the crop and
the projection round-trip by construction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

TWO_PI = 2.0 * math.pi

#: The 8 compass names in counter-clockwise order starting at east (the order of 45° yaw bins).
COMPASS_8: tuple[str, ...] = (
    "east",
    "northeast",
    "north",
    "northwest",
    "west",
    "southwest",
    "south",
    "southeast",
)

#: Unit vectors (east, north) of the 8 compass directions.
COMPASS_VECTORS: dict[str, tuple[float, float]] = {
    name: (math.cos(i * math.pi / 4), math.sin(i * math.pi / 4)) for i, name in enumerate(COMPASS_8)
}


class Point2D(NamedTuple):
    """A ground point in world metres."""

    x: float
    y: float


class Pose4D(NamedTuple):
    """UAV pose: position in world metres (z absolute) and heading yaw in radians."""

    x: float
    y: float
    z: float
    yaw: float

    @property
    def xy(self) -> Point2D:
        return Point2D(self.x, self.y)

    def with_z(self, z: float) -> Pose4D:
        return Pose4D(self.x, self.y, z, self.yaw)


class Bounds(NamedTuple):
    """Axis-aligned map bounds in world metres."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    @property
    def width(self) -> float:
        return self.x_max - self.x_min

    @property
    def height(self) -> float:
        return self.y_max - self.y_min

    def contains(self, x: float, y: float) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max

    def clamp(self, x: float, y: float) -> Point2D:
        return Point2D(min(max(x, self.x_min), self.x_max), min(max(y, self.y_min), self.y_max))


def wrap_angle(a: float) -> float:
    """Wrap an angle to [−π, π)."""
    return (a + math.pi) % TWO_PI - math.pi


def distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    """2D Euclidean distance."""
    return math.hypot(b[0] - a[0], b[1] - a[1])


def bearing(frm: tuple[float, float], to: tuple[float, float]) -> float:
    """Angle of the vector frm→to in the world frame (radians, 0 = east, CCW positive)."""
    return math.atan2(to[1] - frm[1], to[0] - frm[0])


def compass_bearing_deg(frm: tuple[float, float], to: tuple[float, float]) -> float:
    """Navigation bearing in degrees clockwise from north, in [0, 360) — the form people read."""
    return (90.0 - math.degrees(bearing(frm, to))) % 360.0


def compass8(dx: float, dy: float) -> str:
    """8-way compass name of a vector (45° bins centred on E, NE, N, …)."""
    idx = round(math.atan2(dy, dx) / (math.pi / 4)) % 8
    return COMPASS_8[idx]


def front_left(yaw: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Unit vectors of the heading (front) and its left in the world frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c, s), (-s, c)


# --- map pixels ---------------------------------------------------------------------------


def world_to_pixel(x: float, y: float, bounds: Bounds, ppm: float) -> tuple[int, int]:
    """World point → (col, row) map pixel (paper appendix formula)."""
    return round((x - bounds.x_min) * ppm), round((bounds.y_max - y) * ppm)


def pixel_to_world(col: float, row: float, bounds: Bounds, ppm: float) -> Point2D:
    """(col, row) map pixel → world point; inverse of :func:`world_to_pixel` up to rounding."""
    return Point2D(bounds.x_min + col / ppm, bounds.y_max - row / ppm)


def world_to_pixel_array(xy: NDArray[np.float64], bounds: Bounds, ppm: float) -> NDArray[np.float64]:
    """Vectorised world → (col, row), unrounded, for drawing polygons with sub-pixel shifts."""
    out = np.empty_like(xy, dtype=np.float64)
    out[..., 0] = (xy[..., 0] - bounds.x_min) * ppm
    out[..., 1] = (bounds.y_max - xy[..., 1]) * ppm
    return out


# --- the nadir camera ---------------------------------------------------------------------


def altitude(pose: Pose4D, ground_level: float) -> float:
    """Height above ground (the footprint's half side)."""
    return pose.z - ground_level


def footprint(pose: Pose4D, ground_level: float) -> list[Point2D]:
    """Camera footprint corners: front-left, front-right, back-right, back-left (side 2·h)."""
    h = altitude(pose, ground_level)
    (fx, fy), (lx, ly) = front_left(pose.yaw)
    return [
        Point2D(pose.x + h * (fx + lx), pose.y + h * (fy + ly)),
        Point2D(pose.x + h * (fx - lx), pose.y + h * (fy - ly)),
        Point2D(pose.x + h * (-fx - lx), pose.y + h * (-fy - ly)),
        Point2D(pose.x + h * (-fx + lx), pose.y + h * (-fy + ly)),
    ]


def gsd(altitude_m: float, image_size: int) -> float:
    """Ground sample distance in metres per image pixel (2h/N)."""
    return 2.0 * altitude_m / image_size


def image_to_world(
    rows: NDArray[np.float64] | float,
    cols: NDArray[np.float64] | float,
    pose: Pose4D,
    ground_level: float,
    image_size: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Image pixel centres (row, col) of an N×N nadir frame → world (x, y) (ARCHITECTURE §3).

    Accepts fractional pixel coordinates (a mask centroid); integer inputs give pixel centres.
    """
    h = altitude(pose, ground_level)
    n = float(image_size)
    o_r = -1.0 + (2.0 * np.asarray(rows, dtype=np.float64) + 1.0) / n
    o_c = -1.0 + (2.0 * np.asarray(cols, dtype=np.float64) + 1.0) / n
    (fx, fy), (lx, ly) = front_left(pose.yaw)
    x = pose.x - o_r * h * fx - o_c * h * lx
    y = pose.y - o_r * h * fy - o_c * h * ly
    return x, y


def world_to_image(
    x: NDArray[np.float64] | float,
    y: NDArray[np.float64] | float,
    pose: Pose4D,
    ground_level: float,
    image_size: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World (x, y) → fractional image (row, col); exact inverse of :func:`image_to_world`."""
    h = altitude(pose, ground_level)
    n = float(image_size)
    (fx, fy), (lx, ly) = front_left(pose.yaw)
    dx = np.asarray(x, dtype=np.float64) - pose.x
    dy = np.asarray(y, dtype=np.float64) - pose.y
    o_r = -(dx * fx + dy * fy) / h
    o_c = -(dx * lx + dy * ly) / h
    return ((o_r + 1.0) * n - 1.0) / 2.0, ((o_c + 1.0) * n - 1.0) / 2.0


def crop_affine(pose: Pose4D, ground_level: float, image_size: int, bounds: Bounds, ppm: float) -> NDArray[np.float64]:
    """2×3 affine matrix mapping raster pixel (col, row) → frame pixel (c, r) for ``cv2.warpAffine``.

    Derived from the same formulas as :func:`image_to_world` and :func:`world_to_pixel`, so that a
    frame rendered with it projects back exactly. Raster pixel (col, row) has its centre at world
    (x_min + col/s, y_max − row/s) — the convention of :func:`pixel_to_world`.
    """
    h = altitude(pose, ground_level)
    n = float(image_size)
    (fx, fy), (lx, ly) = front_left(pose.yaw)
    # world = (x_min + col/s, y_max − row/s); frame o_r = −(d·front)/h, r = ((o_r+1)n − 1)/2.
    # Expand r and c as affine functions of (col, row).
    k = n / (2.0 * h)
    dx0 = bounds.x_min - pose.x
    dy0 = bounds.y_max - pose.y
    # d = (dx0 + col/s, dy0 − row/s)
    r_col = -k * fx / ppm
    r_row = k * fy / ppm
    r_0 = -k * (dx0 * fx + dy0 * fy) + (n - 1.0) / 2.0
    c_col = -k * lx / ppm
    c_row = k * ly / ppm
    c_0 = -k * (dx0 * lx + dy0 * ly) + (n - 1.0) / 2.0
    return np.array([[c_col, c_row, c_0], [r_col, r_row, r_0]], dtype=np.float64)


def polygon_area(points: Sequence[tuple[float, float]] | NDArray[np.float64]) -> float:
    """Unsigned shoelace area of a simple polygon."""
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 3:
        return 0.0
    x, y = pts[:, 0], pts[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


def polygon_centroid(points: Sequence[tuple[float, float]] | NDArray[np.float64]) -> Point2D:
    """Area centroid of a simple polygon (vertex mean for degenerate ones)."""
    pts = np.asarray(points, dtype=np.float64)
    x, y = pts[:, 0], pts[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    a = cross.sum() / 2.0
    if abs(a) < 1e-9:
        return Point2D(float(x.mean()), float(y.mean()))
    cx = ((x + np.roll(x, -1)) * cross).sum() / (6.0 * a)
    cy = ((y + np.roll(y, -1)) * cross).sum() / (6.0 * a)
    return Point2D(float(cx), float(cy))
