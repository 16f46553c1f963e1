"""The egocentric nadir camera: one ``cv2.warpAffine`` of the orthophoto per frame.

The frame is the square footprint of side 2·h centred on the UAV with the heading at the top
(ARCHITECTURE §3), sampled from the full raster with the affine of
:func:`shared.geometry.crop_affine` — the same formulas as :func:`shared.geometry.image_to_world`,
so a pixel of the frame projects back exactly to the ground point it shows. Pixels outside the
map are black. The output buffer is allocated once per renderer and reused: ``render`` returns a
view of it that the next call overwrites (copy it if you keep it).

Usage (what perception tests need)::

    from services.simulator.render import Renderer, render_view
    frame = render_view(world, Pose4D(x, y, world.ground_level + 50.0, yaw), image_size=512)  # N×N×3 RGB
    r = Renderer(world, 512); frame = r.render(pose)  # reuses one buffer
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from services.simulator.world import World
from shared.errors import InvalidInput
from shared.geometry import Pose4D, crop_affine

Frame = NDArray[np.uint8]
MIN_ALTITUDE_M = 0.5


class Renderer:
    """Renders N×N RGB frames of one world; not thread-safe (one buffer)."""

    def __init__(self, world: World, image_size: int = 512, *, interpolation: int = cv2.INTER_LINEAR) -> None:
        if not 16 <= image_size <= 4096:
            raise InvalidInput(f"image size must be in 16..4096, got {image_size}")
        self.world = world
        self.image_size = image_size
        self.interpolation = interpolation
        self._raster = world.raster()
        self._out = np.zeros((image_size, image_size, 3), dtype=np.uint8)
        self.key: object = None  # who the buffer was last rendered for (callers sharing a renderer)

    def affine(self, pose: Pose4D) -> NDArray[np.float64]:
        if pose.z - self.world.ground_level < MIN_ALTITUDE_M:
            raise InvalidInput(f"altitude {pose.z - self.world.ground_level:.2f} m is below the ground")
        return crop_affine(pose, self.world.ground_level, self.image_size, self.world.bounds, self.world.ppm)

    @property
    def frame(self) -> Frame:
        """The last rendered frame (the internal buffer)."""
        return self._out

    def render(self, pose: Pose4D, key: object = None) -> Frame:
        """The frame at ``pose`` (a view of the internal buffer, valid until the next call)."""
        self.key = key
        cv2.warpAffine(
            self._raster,
            self.affine(pose),
            (self.image_size, self.image_size),
            dst=self._out,
            flags=self.interpolation,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(0, 0, 0),
        )
        return self._out

    def render_raster(self, raster: NDArray[np.uint8], pose: Pose4D, *, nearest: bool = True) -> NDArray[np.uint8]:
        """Any raster on the world's grid (a label or mask image) through the same camera."""
        out = cv2.warpAffine(
            raster,
            self.affine(pose),
            (self.image_size, self.image_size),
            flags=cv2.INTER_NEAREST if nearest else self.interpolation,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        return np.asarray(out, dtype=np.uint8)


def render_view(world: World, pose: Pose4D, image_size: int = 512) -> Frame:
    """One frame as a new array (convenience for tools and tests; the service reuses a Renderer)."""
    return Renderer(world, image_size).render(pose).copy()
