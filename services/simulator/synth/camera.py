"""The sensor pipeline: grain, white balance, tone, vignetting, lens blur, noise and JPEG.

``develop`` turns the painted float canvas into the uint8 orthophoto. Its classic path is the
painter's old ``_finish`` (grain, per-block tint, blur 0.55 px, noise σ 3.2) with the same random
draws; every other step runs only when the style asks for it.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from services.simulator.synth.materials import value_noise
from services.simulator.synth.styles import RenderStyle

Canvas = NDArray[np.float32]
#: Side of one camera frame of the mosaic, in metres: vignetting repeats per frame.
FRAME_M = 80.0
#: Rec. 601 luma weights (RGB order).
LUMA = np.array((0.299, 0.587, 0.114), np.float32)


def develop(
    img: Canvas, style: RenderStyle, tint: NDArray[np.float32], rng: np.random.Generator, ppm: float
) -> NDArray[np.uint8]:
    h, w = img.shape[:2]
    grain = value_noise(h, w, 2.5, rng)
    img *= (1.0 + style.grain * grain)[..., None]
    img *= tint[None, None, :]
    if style.white_balance != (1.0, 1.0, 1.0) or style.exposure != 1.0:
        img *= (np.asarray(style.white_balance, np.float32) * np.float32(style.exposure))[None, None, :]
    if style.contrast != 1.0 or style.saturation != 1.0:
        img = tone(img, style.contrast, style.saturation)
    if style.vignette > 0.0:
        img *= vignette(h, w, style.vignette, round(FRAME_M * ppm))[..., None]
    img = np.asarray(cv2.GaussianBlur(img, (0, 0), style.blur_px), dtype=np.float32)
    img += rng.normal(0.0, style.noise_sigma, size=img.shape).astype(np.float32)
    out = np.asarray(np.clip(img, 0, 255).astype(np.uint8), dtype=np.uint8)
    if style.jpeg_quality is not None:
        out = jpeg(out, style.jpeg_quality)
    return out


def tone(img: Canvas, contrast: float, saturation: float) -> Canvas:
    """Contrast about mid-grey (118) on luma, saturation as the gain of each channel's distance from luma."""
    luma = img @ LUMA
    new_luma = 118.0 + (luma - 118.0) * contrast
    out = new_luma[..., None] + (img - luma[..., None]) * saturation
    return np.asarray(out, dtype=np.float32)


def vignette(h: int, w: int, strength: float, frame_px: int) -> NDArray[np.float32]:
    """Per mosaic frame of ``frame_px``: 1 at a frame's centre falling to ``1 - strength`` in its corners."""
    f = max(2, frame_px)
    ys = ((np.arange(h, dtype=np.float32) % f) - (f - 1) / 2.0) / (f / 2.0)
    xs = ((np.arange(w, dtype=np.float32) % f) - (f - 1) / 2.0) / (f / 2.0)
    r2 = (ys[:, None] ** 2 + xs[None, :] ** 2) / 2.0
    return np.asarray(1.0 - strength * r2, dtype=np.float32)


def jpeg(rgb: NDArray[np.uint8], quality: int) -> NDArray[np.uint8]:
    """An RGB image after a JPEG round-trip at ``quality`` (deterministic: libjpeg has no randomness)."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok, "cv2.imencode failed on a finished orthophoto"
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    assert bgr is not None, "cv2.imdecode failed on its own JPEG"
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
