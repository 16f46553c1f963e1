"""Surface materials for the painter: value noise, grass, gravel and paving, worn asphalt, kerbs, car paint.

Everything here is an effect a style switches on (its amplitude is 0 in ``classic``, which then
never calls these functions and draws none of their random numbers). Textures multiply what was
painted, so the colour of a surface stays the colour its layer chose.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from services.simulator.synth import palette
from services.simulator.synth.styles import RenderStyle
from shared.schemas.vocab import Color

Canvas = NDArray[np.float32]
Mask = NDArray[np.bool_]
LocalPts = list[tuple[float, float]]

#: Car colours that are usually metallic (a bright streak along the roof in sunlight).
METALLIC = frozenset({Color.SILVER, Color.GRAY, Color.BLUE, Color.DARK_BLUE, Color.RED, Color.DARK_RED, Color.GOLD})


def value_noise(h: int, w: int, cell_px: float, rng: np.random.Generator) -> NDArray[np.float32]:
    """Smooth value noise in [-1, 1] over an ``h × w`` image with features of about ``cell_px`` pixels."""
    gh, gw = max(2, int(h / cell_px) + 2), max(2, int(w / cell_px) + 2)
    small = rng.uniform(-1.0, 1.0, size=(gh, gw)).astype(np.float32)
    return np.asarray(cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC), dtype=np.float32)


def grass(img: Canvas, style: RenderStyle, rng: np.random.Generator, ppm: float) -> None:
    """Clumps (≈0.6 m), tussocks (≈3 m) and dry, yellowed patches (≈25 m) on open ground, in place."""
    a = style.grass_texture
    h, w = img.shape[:2]
    clumps = value_noise(h, w, max(2.0, 0.6 * ppm), rng)
    tussock = value_noise(h, w, 3.0 * ppm, rng)
    dry = np.clip(value_noise(h, w, 25.0 * ppm, rng), 0.0, 1.0) ** 1.5
    img *= (1.0 + a * (0.06 * clumps + 0.05 * tussock))[..., None]
    straw = np.array((150.0, 140.0, 88.0), np.float32)
    k = (0.45 * a * dry)[..., None]
    img[:] = img * (1.0 - k) + straw[None, None, :] * k * (0.9 + 0.1 * tussock[..., None])


def surface(
    img: Canvas, weight: NDArray[np.float32], kind: str, amount: float, rng: np.random.Generator, ppm: float
) -> None:
    """Texture a region of ``img`` (``weight`` its anti-aliased coverage, same size) in place.

    ``gravel``: per-pixel stones with a colour spread; ``paving``: fine grain and a faint block grid;
    ``asphalt``: grain, a few darker patches and oil stains.
    """
    h, w = weight.shape
    if kind == "gravel":
        stones = rng.normal(0.0, 0.09, size=(h, w, 3)).astype(np.float32) * 0.4
        stones += rng.normal(0.0, 0.09, size=(h, w, 1)).astype(np.float32)
        tex = 1.0 + amount * stones
    elif kind == "paving":
        grid = np.ones((h, w), np.float32)
        step = max(2, round(0.6 * ppm))
        grid[::step, :] = 0.93
        grid[:, :: max(2, round(0.3 * ppm))] *= 0.97
        tex = (grid + amount * 0.04 * rng.normal(0.0, 1.0, size=(h, w)).astype(np.float32))[..., None]
    else:
        tex2 = 1.0 + amount * (0.035 * rng.normal(0.0, 1.0, size=(h, w)) + 0.05 * value_noise(h, w, 4.0 * ppm, rng))
        for _ in range(int(rng.integers(0, 4))):
            cx, cy = float(rng.uniform(0, w)), float(rng.uniform(0, h))
            r = float(rng.uniform(0.5, 1.2)) * ppm
            cv2.ellipse(tex2, (round(cx), round(cy)), (round(r), round(r * 0.7)), 0, 0, 360, 0.8, -1, cv2.LINE_AA)
        tex = np.asarray(tex2, np.float32)[..., None]
    wt = weight[..., None]
    img *= 1.0 - wt + wt * tex


def road_wear(before: Canvas, img: Canvas, style: RenderStyle, rng: np.random.Generator, ppm: float) -> None:
    """Wear what the road painter drew (``img`` against ``before``), whatever the road's shape, in place.

    The carriageway is the dark part of what changed; it gets grain, patches of newer and older
    asphalt along it, and its markings fade where the wear noise is high. A kerb line is drawn
    around the carriageway when the style gives a kerb colour.
    """
    changed = np.any(img != before, axis=2)
    if not changed.any():
        return
    h, w = changed.shape
    a = style.road_wear
    lum = img.mean(axis=2)
    inner = cv2.erode(changed.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)  # not the AA rim
    dark = (inner & (lum < 125.0)).astype(np.uint8)
    k = max(3, round(0.8 * ppm) | 1)
    carriage = cv2.morphologyEx(dark, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8)).astype(bool) & changed
    fine = rng.normal(0.0, 1.0, size=(h, w)).astype(np.float32)
    blotch = value_noise(h, w, 6.0 * ppm, rng)
    gain = 1.0 + a * (0.03 * fine + 0.06 * blotch)
    patches = np.zeros((h, w), np.float32)
    for _ in range(int(rng.integers(6, 14) * max(1.0, h * w / 1.5e6))):
        cx, cy = float(rng.uniform(0, w)), float(rng.uniform(0, h))
        sx, sy = float(rng.uniform(1.5, 6.0)) * ppm, float(rng.uniform(1.5, 6.0)) * ppm
        tone = float(rng.choice([-0.14, -0.08, 0.07]))
        cv2.rectangle(patches, (round(cx - sx), round(cy - sy)), (round(cx + sx), round(cy + sy)), tone, -1)
    gain += a * patches
    marks = carriage & (lum > 150.0)
    fade = np.clip(a * (0.55 * value_noise(h, w, 1.5 * ppm, rng) + 0.25), 0.0, 0.85)
    asphalt = img[carriage & ~marks].mean(axis=0) if (carriage & ~marks).any() else np.full(3, 80.0, np.float32)
    img[marks] = img[marks] * (1.0 - fade[marks, None]) + asphalt[None, :] * fade[marks, None]
    img[carriage] *= gain[carriage, None]
    if style.kerb_rgb is not None:
        ring = cv2.dilate(carriage.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~carriage & changed
        img[ring] = img[ring] * 0.3 + np.asarray(style.kerb_rgb, np.float32)[None, :] * 0.7


def roof_tone(color: Color, rng: np.random.Generator) -> NDArray[np.float32]:
    """A roof colour drawn from the realistic tones of its name (clay, concrete tile, slate...)."""
    tones = palette.ROOF_TONES.get(color)
    if not tones:
        return np.array(palette.ROOF_RGB.get(color, (120, 120, 120)), np.float32)
    i = int(rng.integers(0, len(tones)))
    j = int(rng.integers(0, len(tones)))
    t = float(rng.uniform(0.0, 1.0))
    mix = np.array(tones[i], np.float32) * (1.0 - t) + np.array(tones[j], np.float32) * t
    return np.asarray(mix, np.float32)


def car_finish(
    kind: str,
    color: Color,
    length: float,
    width: float,
    body: NDArray[np.float32],
    glass: NDArray[np.float32],
    side_gain: tuple[float, float],
    rng: np.random.Generator,
) -> list[tuple[LocalPts, NDArray[np.float32]]]:
    """Extra paint for a car or van in its own frame (u forward, v left): what to fill, in order.

    Sunlit and shaded halves of the body (``side_gain`` for the left and right flank), a rear
    window, a sky reflection across the windscreen, and on metallic paint a highlight along the roof.
    """
    hl, hw = length / 2.0, width / 2.0
    out: list[tuple[LocalPts, NDArray[np.float32]]] = []
    inset = 0.12
    for v0, v1, g in ((hw - inset, 0.0, side_gain[0]), (0.0, -hw + inset, side_gain[1])):
        out.append((_rect(hl - inset, -hl + inset, v0, v1), np.clip(body * g, 0, 255).astype(np.float32)))
    if kind != "Car":
        return out
    sky = np.clip(glass * 1.6 + 24.0, 0, 255).astype(np.float32)
    out.append((_rect(hl - 0.27 * length, -hl + 0.2 * length, hw - 0.1, -hw + 0.1), glass))
    out.append((_rect(hl - 0.22 * length, hl - 0.27 * length, hw - 0.18, -hw + 0.18), sky))  # windscreen glare
    out.append((_rect(-hl + 0.2 * length, -hl + 0.12 * length, hw - 0.16, -hw + 0.16), glass * 0.9))  # rear window
    roof = np.clip(body * 1.06 + 6.0, 0, 255).astype(np.float32)
    out.append((_rect(hl - 0.4 * length, -hl + 0.3 * length, hw - 0.26, -hw + 0.26), roof))
    if color in METALLIC and rng.random() < 0.7:
        sheen = np.clip(body * 1.3 + 28.0, 0, 255).astype(np.float32)
        v = (hw - 0.26) * (0.4 if side_gain[0] >= side_gain[1] else -0.4)
        band = 0.12 * math.copysign(1.0, v)
        out.append((_rect(hl - 0.42 * length, -hl + 0.32 * length, v + band, v - band), sheen))
    return out


def _rect(u0: float, u1: float, v0: float, v1: float) -> LocalPts:
    return [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]
