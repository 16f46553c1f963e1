"""Small painted top-down scenes for the classical stages' tests (independent of the simulator).

Objects are painted in metres on a north-up frame with the features a real aerial image has and
the detector relies on — cars with dark glass across the body and a cast shadow, pitched roofs
with two facets lit differently, a ridge and an outline, lawns — plus sensor noise. Each painter
returns the object's centre in frame pixels so tests can check positions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from shared.schemas.observation import ObservationHeader

ASPHALT = (84, 84, 88)
LOT = (94, 93, 95)
PAVEMENT = (168, 166, 158)
GRASS = (88, 122, 62)
GLASS = (34, 38, 46)


@dataclass
class Scene:
    size: int = 512
    altitude: float = 50.0
    angle_deg: float = 0.0  # the street grid's direction in the image
    img: NDArray[np.float32] = field(init=False)

    def __post_init__(self) -> None:
        self.img = np.empty((self.size, self.size, 3), np.float32)
        self.img[:] = GRASS

    @property
    def ppm(self) -> float:
        return self.size / (2.0 * self.altitude)

    @property
    def header(self) -> ObservationHeader:
        return ObservationHeader(
            episode_id="painted",
            step=0,
            pose=(0.0, 0.0, 10.0 + self.altitude, 0.0),
            ground_level=10.0,
            image_size=self.size,
        )

    def _px(self, x: float, y: float) -> tuple[float, float]:
        """Scene metres (x along the street, y across; origin at the frame centre) → pixels."""
        a = math.radians(self.angle_deg)
        u = x * math.cos(a) - y * math.sin(a)
        v = x * math.sin(a) + y * math.cos(a)
        return self.size / 2.0 + u * self.ppm, self.size / 2.0 + v * self.ppm

    def rect(
        self, x: float, y: float, length: float, width: float, colour: tuple[float, ...], turn: float = 0.0
    ) -> None:
        cx, cy = self._px(x, y)
        box = cv2.boxPoints(((cx, cy), (length * self.ppm, width * self.ppm), self.angle_deg + turn))
        cv2.fillConvexPoly(
            self.img, np.round(box * 16).astype(np.int32), tuple(float(c) for c in colour), cv2.LINE_AA, 4
        )

    def car(
        self, x: float, y: float, colour: tuple[int, int, int], *, length: float = 4.5, across: bool = False
    ) -> tuple[float, float]:
        """A car with its long side along the street (or ``across`` it), glass and a shadow."""
        turn = 90.0 if across else 0.0
        width = 0.4 * length
        sx, sy = (0.35, 0.5)
        self.rect(x + sx, y + sy, length, width, tuple(c * 0.62 for c in ASPHALT), turn)  # shadow
        self.rect(x, y, length, width, tuple(c * 0.82 for c in colour), turn)
        self.rect(x, y, length - 0.24, width - 0.24, colour, turn)
        d = (1.0, 0.0) if not across else (0.0, 1.0)
        for offset, extent in ((0.17, 0.13), (-0.25, 0.1)):  # windscreen, rear window
            self.rect(x + d[0] * offset * length, y + d[1] * offset * length, extent * length, width - 0.2, GLASS, turn)
        return self._px(x, y)

    def van(
        self, x: float, y: float, colour: tuple[int, int, int], *, length: float = 5.6, front: float = 1.0
    ) -> tuple[float, float]:
        """A van along the street: one long roof, the windscreen near the ``front`` end (+1: towards
        +x) with the bonnet beyond it, and a shadow."""
        width = 2.0
        self.rect(x + 0.35, y + 0.5, length, width, tuple(c * 0.62 for c in ASPHALT))  # shadow
        self.rect(x, y, length, width, tuple(c * 0.82 for c in colour))
        self.rect(x, y, length - 0.24, width - 0.24, colour)
        self.rect(x + front * 0.35 * length, y, 0.1 * length, width - 0.24, GLASS)  # windscreen
        return self._px(x, y)

    def box(self, x: float, y: float, colour: tuple[int, int, int], *, length: float = 4.6) -> tuple[float, float]:
        """A windowless car-sized box with its shadow off one end: the shape of a van's roof without
        the van (the glass of a van is its windscreen, the dark beyond this one is ground in shade)."""
        width = 1.9
        self.rect(x + 0.6, y + 0.35, length, width, tuple(c * 0.55 for c in ASPHALT))  # shadow
        self.rect(x, y, length, width, colour)
        return self._px(x, y)

    def house(
        self, x: float, y: float, width: float, depth: float, colour: tuple[int, int, int]
    ) -> tuple[float, float]:
        """A gable roof, ridge along the street: the street-side facet lit, the far one in shade."""
        self.rect(x + 0.5, y + depth / 2 + 1.6, width, 3.2, tuple(c * 0.55 for c in GRASS))  # its shadow
        base = np.array(colour, np.float32)
        self.rect(x, y - depth / 4, width, depth / 2, base * 1.2)
        self.rect(x, y + depth / 4, width, depth / 2, base * 0.8)
        self.rect(x, y, width, 0.25, base * 0.7)  # ridge
        for side in (-1, 1):  # outline
            self.rect(x + side * width / 2, y, 0.2, depth, base * 0.75)
            self.rect(x, y + side * depth / 2, width, 0.2, base * 0.75)
        return self._px(x, y)

    def frame(self, seed: int = 0) -> NDArray[np.uint8]:
        img = cv2.GaussianBlur(self.img, (0, 0), 0.55)
        img = img + np.random.default_rng(seed).normal(0, 3.0, img.shape).astype(np.float32)
        return np.clip(img, 0, 255).astype(np.uint8)
