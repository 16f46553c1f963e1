"""Re-lighting rendered frames, for ``geonav perception eval --light``: robustness without a new world.

A detector tuned on a few render styles should hold up under light it was not tuned on. Rather
than looking at a held-out style, the evaluation re-lights the frames of the tuned styles with
transforms that model what light does to a camera, each a per-channel affine map in linear RGB
(``lin → scale·lin + offset``, then sRGB encoding and clipping, as a sensor saturates):

- ``exposure-0.5``, ``exposure-0.7``: less light (or a shorter exposure), every channel scaled;
- ``warm-sun``: a low sun, von Kries from D65 to CIE illuminant A, half way (in log gain);
- ``cool-sky``: shade under a clear sky, von Kries from D65 to D75;
- ``haze``: Koschmieder's model ``I = J·t + A·(1 − t)``, a grey airlight A veiling the scene.

The von Kries gains are the ratios of the two illuminants' whites in linear sRGB, rescaled to keep
the luminance of a white: a change of light, not of exposure. ``none`` is the identity.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import u8
from services.perception.backends.exposure import channel_table
from shared.errors import InvalidInput

Floats = NDArray[np.float64]

_XYZ_TO_SRGB = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
_LUMA = np.array([0.2126, 0.7152, 0.0722])
#: CIE 1931 (x, y) chromaticities of the reference whites
D65_XY = (0.31271, 0.32902)
A_XY = (0.44757, 0.40745)
D75_XY = (0.29902, 0.31485)
WARM_STRENGTH = 0.5  # how far (in log gain) the warm sun goes from D65 towards illuminant A
HAZE_T = 0.7  # transmission t of the haze
HAZE_AIRLIGHT = 0.5  # linear level of the grey airlight A


def white_rgb(xy: tuple[float, float]) -> Floats:
    """Linear sRGB of the white of chromaticity ``xy`` (Y = 1)."""
    x, y = xy
    return np.asarray(_XYZ_TO_SRGB @ np.array([x / y, 1.0, (1.0 - x - y) / y]), dtype=np.float64)


def von_kries(target: tuple[float, float], strength: float = 1.0) -> Floats:
    """Gains from D65 light to ``target`` light, ``strength`` of the way in log gain, a white's luminance kept."""
    ratio = white_rgb(target) / white_rgb(D65_XY)
    gains = np.power(ratio, strength)
    return np.asarray(gains / float(gains @ _LUMA), dtype=np.float64)


@dataclass(frozen=True)
class Light:
    """``lin → scale·lin + offset`` per channel, in linear RGB."""

    name: str
    scale: tuple[float, float, float]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def table(self) -> NDArray[np.uint8]:
        return channel_table(np.asarray(self.scale), np.asarray(self.offset))

    def transform(self) -> Callable[[NDArray[np.uint8]], NDArray[np.uint8]]:
        """The frame transform (one ``cv2.LUT``); the identity returns its input."""
        if self.name == "none":
            return _same
        table = self.table()
        return lambda frame: u8(cv2.LUT(frame, table))


def _same(frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return frame


def _triple(v: Floats) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def lights() -> dict[str, Light]:
    """Every light by name, ``none`` first."""
    haze = HAZE_AIRLIGHT * (1.0 - HAZE_T)
    out = [
        Light("none", (1.0, 1.0, 1.0)),
        Light("exposure-0.5", (0.5, 0.5, 0.5)),
        Light("exposure-0.7", (0.7, 0.7, 0.7)),
        Light("warm-sun", _triple(von_kries(A_XY, WARM_STRENGTH))),
        Light("cool-sky", _triple(von_kries(D75_XY))),
        Light("haze", (HAZE_T, HAZE_T, HAZE_T), (haze, haze, haze)),
    ]
    return {light.name: light for light in out}


def parse_lights(spec: str) -> list[Light]:
    """``','``-separated light names (``all``: every light) → lights, in the order given."""
    known = lights()
    names = list(known) if spec.strip() == "all" else [s.strip() for s in spec.split(",") if s.strip()]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InvalidInput(f"unknown light {unknown[0]!r} (known: {', '.join(known)}, or all)")
    if not names:
        raise InvalidInput("--light names no light")
    return [known[n] for n in names]
