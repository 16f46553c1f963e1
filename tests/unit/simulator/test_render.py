"""The renderer and the projection round-trip: where an object appears is where it is."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from services.simulator.render import Renderer, render_view
from services.simulator.world import GroundTruthObject, World
from shared.geometry import Bounds, Point2D, Pose4D, image_to_world, world_to_image, world_to_pixel_array
from shared.schemas.priors import Landmark
from shared.schemas.vocab import ObjectClass


class FlatWorld(World):
    """A hand-made raster: black everywhere but a few coloured discs at known places."""

    def __init__(self, raster: np.ndarray, bounds: Bounds, ppm: float, ground: float = 5.0) -> None:
        self._r, self._b, self._ppm, self._g = raster, bounds, ppm, ground

    name = property(lambda self: "flat")  # type: ignore[assignment]
    bounds = property(lambda self: self._b)  # type: ignore[assignment]
    ground_level = property(lambda self: self._g)  # type: ignore[assignment]
    ppm = property(lambda self: self._ppm)  # type: ignore[assignment]
    objects: Sequence[GroundTruthObject] = ()  # type: ignore[assignment]
    landmarks: Sequence[Landmark] = ()  # type: ignore[assignment]

    def raster(self) -> np.ndarray:
        return self._r


B = Bounds(100.0, 200.0, 300.0, 400.0)
PPM = 5.0
MARK = Point2D(190.0, 310.0)


def marker_world() -> FlatWorld:
    raster = np.zeros((1000, 1000, 3), np.uint8)
    col, row = world_to_pixel_array(np.array([MARK]), B, PPM)[0]
    cv2.circle(raster, (round(col * 16), round(row * 16)), round(1.2 * PPM * 16), (255, 0, 0), -1, cv2.LINE_AA, 4)
    return FlatWorld(raster, B, PPM)


def blob_centroid(mask: np.ndarray) -> tuple[float, float]:
    ys, xs = np.nonzero(mask)
    w = mask[ys, xs].astype(np.float64)
    return float((ys * w).sum() / w.sum()), float((xs * w).sum() / w.sum())


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-30, 30), st.floats(-30, 30), st.floats(20, 80), st.floats(-math.pi, math.pi), st.sampled_from([256, 512])
)
def test_marker_pixel_projects_back_within_half_a_metre(dx, dy, alt, yaw, n):
    world = marker_world()
    pose = Pose4D(MARK.x + dx, MARK.y + dy, world.ground_level + alt, yaw)
    r0, c0 = world_to_image(MARK.x, MARK.y, pose, world.ground_level, n)
    margin = 2.0 * n / (2 * alt)  # the disc (radius 1.2 m) must be whole inside the frame
    assume(margin < float(r0) < n - 1 - margin and margin < float(c0) < n - 1 - margin)
    frame = Renderer(world, n).render(pose)
    r, c = blob_centroid(frame[..., 0])
    x, y = image_to_world(r, c, pose, world.ground_level, n)
    assert math.hypot(float(x) - MARK.x, float(y) - MARK.y) < 0.5


def test_heading_is_the_top_of_the_image():
    world = marker_world()
    for yaw, (dx, dy) in ((math.pi / 2, (0, -20)), (0.0, (-20, 0)), (math.pi, (20, 0)), (-math.pi / 2, (0, 20))):
        # the marker is 20 m ahead of the UAV, so it must be in the upper half, centred left-right
        frame = Renderer(world, 512).render(Pose4D(MARK.x + dx, MARK.y + dy, 55.0, yaw))
        r, c = blob_centroid(frame[..., 0])
        assert r < 256 - 80 and abs(c - 255.5) < 3


def test_outside_the_map_is_black_and_the_buffer_is_reused():
    world = marker_world()
    r = Renderer(world, 128)
    corner = r.render(Pose4D(B.x_min, B.y_max, 55.0, 0.3))
    first = corner
    assert corner[:8, :8].max() == 0 or corner[-8:, -8:].max() == 0
    again = r.render(Pose4D(150.0, 300.0, 55.0, 0.0))
    assert again is first  # one buffer, no per-step allocation


def test_ground_truth_objects_project_back(dataset):
    """Footprints of real generated cars and houses, rendered through the camera, land where they are."""
    world = dataset.world(dataset.map_names()[0])
    objs = [o for o in world.objects if o.object_class in (ObjectClass.CAR, ObjectClass.BUILDING)][:40]
    h, w = world.raster().shape[:2]
    renderer = Renderer(world, 512)
    rng = np.random.default_rng(0)
    for o in objs:
        mask = np.zeros((h, w), np.uint8)
        pts = world_to_pixel_array(np.asarray(o.polygon, dtype=np.float64), world.bounds, world.ppm)
        cv2.fillPoly(mask, [np.round(pts * 16).astype(np.int32)], 255, cv2.LINE_AA, 4)
        pose = Pose4D(
            o.position.x + rng.uniform(-20, 20),
            o.position.y + rng.uniform(-20, 20),
            world.ground_level + 50.0,
            float(rng.uniform(-math.pi, math.pi)),
        )
        view = renderer.render_raster(mask, pose, nearest=False)
        if view.sum() < mask.sum() * 0.9:  # cut by the frame or the map edge
            continue
        r, c = blob_centroid(view)
        x, y = image_to_world(r, c, pose, world.ground_level, 512)
        cx, cy = (
            blob_centroid(mask)[1] / world.ppm + world.bounds.x_min,
            world.bounds.y_max - blob_centroid(mask)[0] / world.ppm,
        )
        assert math.hypot(float(x) - cx, float(y) - cy) < 0.5
        # and the object's stated position is where it is drawn
        assert math.hypot(cx - o.position.x, cy - o.position.y) < 0.5


def test_render_view_on_a_generated_world_is_textured(dataset):
    world = dataset.world(dataset.map_names()[0])
    b = world.bounds
    frame = render_view(world, Pose4D((b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2, world.ground_level + 50, 0.7))
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    # not flat colour: many distinct colours, noticeable local variance
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5000
    assert float(frame.std()) > 20.0


def test_world_to_image_of_a_frame_corner():
    pose = Pose4D(0.0, 0.0, 50.0, math.pi / 2)  # north up
    r, c = world_to_image(-50 + 50 / 512, 50 - 50 / 512, pose, 0.0, 512)
    assert float(r) == pytest.approx(0.0, abs=1e-9) and float(c) == pytest.approx(0.0, abs=1e-9)


def test_frame_noise_is_fresh_per_step_and_deterministic_per_seed():
    import numpy as np

    from services.simulator.render import FrameNoise

    base = np.full((64, 64, 3), 128, dtype=np.uint8)
    noise = FrameNoise(64, sigma=3.0)

    def noisy(seed: int, step: int) -> np.ndarray:
        f = base.copy()
        noise.apply(f, seed, step)
        return f

    assert (noisy(1, 5) == noisy(1, 5)).all()
    assert (noisy(1, 5) != noisy(1, 6)).any()
    assert (noisy(1, 5) != noisy(2, 5)).any()
    assert abs(float(noisy(0, 0).astype(float).mean()) - 128.0) < 1.0
