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


class FrameNoise:
    """Per-frame sensor noise: a fresh pattern for every (seed, step), deterministic, ~0.3 ms.

    The orthophoto carries its own (fixed) noise; a real camera adds new noise to every frame, so two
    runs of an episode with different seeds see slightly different images — that is what makes the
    benchmark's repeats differ. Patterns come from a small precomputed bank (positive and negative
    planes picked independently), so nothing big is allocated per frame.
    """

    BANK = 8

    def __init__(self, image_size: int, sigma: float) -> None:
        rng = np.random.default_rng(0x5E75)
        noise = np.clip(rng.normal(0.0, sigma, (self.BANK, image_size, image_size, 3)), -3 * sigma, 3 * sigma)
        self._pos = np.clip(noise, 0, None).round().astype(np.uint8)
        self._neg = np.clip(-noise, 0, None).round().astype(np.uint8)

    def apply(self, frame: Frame, seed: int, step: int) -> None:
        a = (seed * 1_000_003 + step * 7_919) % self.BANK
        b = (seed * 104_729 + step * 15_485_863 + 3) % self.BANK
        cv2.add(frame, self._pos[a], dst=frame)
        cv2.subtract(frame, self._neg[b], dst=frame)


class Renderer:
    """Renders N×N RGB frames of one world; not thread-safe (one buffer)."""

    def __init__(
        self,
        world: World,
        image_size: int = 512,
        *,
        interpolation: int = cv2.INTER_LINEAR,
        noise_sigma: float = 0.0,
    ) -> None:
        if not 16 <= image_size <= 4096:
            raise InvalidInput(f"image size must be in 16..4096, got {image_size}")
        self.world = world
        self.image_size = image_size
        self.interpolation = interpolation
        self._raster = world.raster()
        self._out = np.zeros((image_size, image_size, 3), dtype=np.uint8)
        self._noise = FrameNoise(image_size, noise_sigma) if noise_sigma > 0 else None
        self.key: object = None  # who the buffer was last rendered for (callers sharing a renderer)

    def affine(self, pose: Pose4D) -> NDArray[np.float64]:
        if pose.z - self.world.ground_level < MIN_ALTITUDE_M:
            raise InvalidInput(f"altitude {pose.z - self.world.ground_level:.2f} m is below the ground")
        return crop_affine(pose, self.world.ground_level, self.image_size, self.world.bounds, self.world.ppm)

    @property
    def frame(self) -> Frame:
        """The last rendered frame (the internal buffer)."""
        return self._out

    def render(self, pose: Pose4D, key: object = None, *, noise: tuple[int, int] | None = None) -> Frame:
        """The frame at ``pose`` (a view of the internal buffer, valid until the next call).

        ``noise=(seed, step)`` adds that frame's sensor noise when the renderer has a noise level.
        """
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
        if noise is not None and self._noise is not None:
            self._noise.apply(self._out, *noise)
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
