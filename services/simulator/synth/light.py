"""Sunlight for the painter: where shadows fall and how long, how dark and soft, how facets are lit.

World vectors are (x east, y north). A style either gives the sun (a compass azimuth and an
elevation, so a shadow is ``height / tan(elevation)`` long and points away from the azimuth) or
keeps the classic per-block draw, which must stay as it was: same random draws, same arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from services.simulator.synth.scene import SceneObject
from services.simulator.synth.styles import RenderStyle

SHIFT = 3
Vec = tuple[float, float]
ToPixels = Callable[[Iterable[tuple[float, float]]], NDArray[np.int32]]


@dataclass(frozen=True, slots=True)
class Sun:
    #: Unit horizontal vector along which shadows fall (away from the sun).
    shadow_dir: Vec
    #: Shadow length per metre of height.
    shadow_k: float
    #: Elevation in radians; ``None`` for the classic sun, whose facets are shaded linearly.
    elevation: float | None = None

    @property
    def to_sun(self) -> Vec:
        return (-self.shadow_dir[0], -self.shadow_dir[1])


def sun_for(style: RenderStyle, rng: np.random.Generator) -> Sun:
    """The block's sun: two draws from ``rng`` either way (classic first, exactly as before styles)."""
    if style.sun_azimuth_deg is None:
        a = math.radians(70.0 + float(rng.uniform(-15.0, 15.0)))  # shadows fall towards the north-east
        shadow_k = float(rng.uniform(0.45, 0.7))  # shadow length per metre of height
        return Sun((math.cos(a), math.sin(a)), shadow_k)
    j = style.sun_jitter_deg
    az = math.radians(style.sun_azimuth_deg + float(rng.uniform(-j, j)))
    el = math.radians(min(85.0, max(3.0, style.sun_elevation_deg + float(rng.uniform(-j, j)) / 3.0)))
    return Sun((-math.sin(az), -math.cos(az)), 1.0 / math.tan(el), el)


def facet_gain(sun: Sun, style: RenderStyle, normal: Vec, pitch_deg: float | None = None) -> float:
    """Brightness factor of a roof facet whose horizontal outward normal is ``normal``.

    Classic: ``1 + 0.28 · (normal · to_sun)``. With a style's ``facet_ambient``: Lambert, the facet's
    3-D normal (tilted by the pitch) against the sun vector, ambient plus diffuse, relative to a
    facet that faces across the sun (so the mean roof tone stays the colour name's tone).
    """
    to_sun = sun.to_sun
    along = normal[0] * to_sun[0] + normal[1] * to_sun[1]
    if style.facet_ambient is None or sun.elevation is None:
        return 1.0 + 0.28 * along
    p = math.radians(style.roof_pitch_deg if pitch_deg is None else pitch_deg)
    ce, se = math.cos(sun.elevation), math.sin(sun.elevation)
    amb = style.facet_ambient
    direct = max(0.0, math.sin(p) * ce * along + math.cos(p) * se)
    across = math.cos(p) * se
    return float(np.clip((amb + (1.0 - amb) * direct) / (amb + (1.0 - amb) * across), 0.4, 1.7))


def lit(base: NDArray[np.float32], gain: float) -> NDArray[np.float32]:
    return np.asarray(np.clip(base * gain, 0, 255), dtype=np.float32)


def shadow_map(
    px: ToPixels,
    shape: tuple[int, int],
    objs: Sequence[SceneObject],
    sun: Sun,
    darkness: float,
    sigma_px: float,
    keep_footprint: bool = True,
    crown_base: float = 0.0,
) -> NDArray[np.float32]:
    """Light left on the ground (1 lit, ``darkness`` in full shadow), penumbra blurred by ``sigma_px``.

    A shadow is the convex hull of the footprint and the footprint moved ``height · shadow_k``
    along the shadow direction; the footprint itself is relit unless ``keep_footprint`` is False
    (a canopy shades the ground under it). With ``crown_base`` > 0 (trees), the shadow is that of a
    crown from ``crown_base · height`` up to the top, plus a trunk: under a low sun it falls away
    from the tree instead of joining it in one long band.
    """
    shade = np.ones(shape, np.float32)
    dx, dy = sun.shadow_dir
    hulls = []
    for o in objs:
        k = o.height * sun.shadow_k
        k0 = crown_base * k
        pts = [(x + dx * k0, y + dy * k0) for x, y in o.polygon] + [(x + dx * k, y + dy * k) for x, y in o.polygon]
        hulls.append(cv2.convexHull(px(pts)))
        if k0 > 0.0:
            cx, cy = o.position
            t = 0.15
            trunk = [(cx - dy * t, cy + dx * t), (cx + dy * t, cy - dx * t)]
            trunk += [(x + dx * k0, y + dy * k0) for x, y in reversed(trunk)]
            hulls.append(cv2.convexHull(px(trunk)))
    cv2.fillPoly(shade, hulls, darkness, lineType=cv2.LINE_AA, shift=SHIFT)
    if keep_footprint:
        cv2.fillPoly(shade, [px(o.polygon) for o in objs], 1.0, lineType=cv2.LINE_AA, shift=SHIFT)
    return np.asarray(cv2.GaussianBlur(shade, (0, 0), sigma_px), dtype=np.float32)


def apply_shade(
    img: NDArray[np.float32], soft: NDArray[np.float32], darkness: float, tint: Sequence[float] | None
) -> None:
    """Darken ``img`` in place; with a tint the full shadow is ``darkness · tint`` per channel."""
    if tint is None:
        img *= soft[..., None]
        return
    depth = (1.0 - soft) / max(1e-6, 1.0 - darkness)  # 0 lit .. 1 full shadow
    full = np.clip(darkness * np.asarray(tint, np.float32), 0.0, 1.0)
    img *= 1.0 - depth[..., None] * (1.0 - full)[None, None, :]
