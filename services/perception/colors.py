"""Colour names of segmented objects, from colour science rather than from any renderer's palette.

The pipeline, all of it vectorised over objects × sample pixels:

1. **sRGB → CIELAB** (IEC 61966-2-1 sRGB decoding, the sRGB→XYZ matrix, CIE 1976 L*a*b* against the
   D65 white), in numpy.
2. **Illumination normalisation** (:func:`grey_world_gains`): a von Kries gain per linear channel so
   that the frame's near-neutral pixels (roads, pavements, concrete: the bulk of an aerial city
   frame) average to grey — grey-world, refined to the pixels that can be grey so that lawns and
   trees do not tint the estimate. The gains keep the frame's luminance.
   **Tone** (:func:`frame_tone`): the frame's lightness is normalised too, because white, silver
   and gray (and red / dark red, blue / dark blue) differ by lightness alone, and exposure, flat
   light or haze move every L* of a frame together. The frame's median surface is taken to have a
   mid urban albedo (:data:`TONE_MEDIAN_L`): an exposure, undone as one factor on L* + 16, a*
   and b*; then the span from its median to its 95th percentile of L* is stretched towards
   :data:`TONE_SPAN`, by at most :data:`TONE_MAX_GAIN` and never compressed (flat light and haze
   narrow the span; a frame that holds many white roofs widens it).
3. **What is not the object's colour is masked** per object: windscreens, windows and cast shadows
   (darker than the object's bright quartile by :data:`GLASS_DROP` L* and low in chroma) and
   specular highlights (brighter than it by :data:`SPECULAR_RISE` and low in chroma).
4. **Chromatic or achromatic, with hysteresis** on chroma C*ab: an object is chromatic when at least
   :data:`CHROMATIC_FRACTION` of its remaining pixels reach :data:`CHROMA_HIGH`; its colour is then
   read from every pixel down to :data:`CHROMA_LOW`, so the shaded facet of a red roof (lower L*
   and C*, same hue) stays red instead of pulling the estimate to gray. An achromatic object's colour
   is read from all its remaining pixels. Hue and chroma are their medians, and so is lightness,
   except on **bodies** (vehicles, :data:`BODY_LIGHTNESS_QUANTILE`): a body's roof, bonnet and boot
   face the sky like the ground does and its sides turn away from it, so shading only ever darkens
   the rest of it and its colour is that of its lit, upper part (glints are already masked). A
   pitched roof is the other case: one facet is turned towards the sun as much as the other is
   away, so the median of its facets is the lightness of a surface lit as the ground is.
5. **Names** (:mod:`iscc_nbs`): CIE94 colour difference (ΔE*94 with the textile parametric factor
   k_L = 2, lightness half-weighted: shade and sun move L* far more than hue; the sample's chroma
   relit to each reference's lightness, which makes hue and chroma shading-invariant) to the 267 ISCC–NBS
   centroid colours, each mapped onto the vocabulary; a vocabulary name's distance is that of its
   nearest centroid, plus :data:`KIND_PENALTY` when the name's kind (achromatic: white, silver, gray,
   black) disagrees with step 4 — scaled by how sure step 4 is, so that an object at the chromatic
   threshold keeps names of both kinds in its distribution. The distribution is ``softmax(−ΔE / TEMPERATURE)`` over the
   vocabulary; the name is its top-1 and the confidence its probability.

:func:`name_samples` names many objects at once (K objects × S sample pixels); :func:`name_pixels`
is the one-object form for mask-based backends, with the same result, so colour names mean the same
thing whichever backend produced them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.perception.iscc_nbs import srgb_table, vocabulary_name
from shared.schemas.vocab import Color

Floats = NDArray[np.float64]

# CHROMA_HIGH, CHROMA_LOW, CHROMATIC_FRACTION and TEMPERATURE were chosen on the tuning worlds only
# (accuracy, and for TEMPERATURE the log-likelihood of the true name); their provenance is in the
# tuning ledger. The rest are fixed by the method.

#: Chroma C*ab at which a pixel is surely coloured, and down to which a coloured object's pixels count.
CHROMA_HIGH = 15.0
CHROMA_LOW = 10.0
#: Fraction of an object's pixels that must reach CHROMA_HIGH for it to be chromatic.
CHROMATIC_FRACTION = 0.5
#: Glass / shadow: this much L* below the object's bright quartile (and below CHROMA_LOW).
GLASS_DROP = 20.0
#: Specular highlight: this much L* above the object's bright quartile (and below CHROMA_LOW).
SPECULAR_RISE = 12.0
#: CIE94 parametric lightness factor (1: graphic arts, 2: textiles).
K_L = 2.0
#: Largest factor by which a sample's chroma is relit to a reference's lightness (see :func:`delta_e94`).
RELIGHT_MAX = 2.0
#: Added to the ΔE of a name of the other kind than the object's (chromatic vs achromatic).
KIND_PENALTY = 15.0
#: Softmax temperature in ΔE*94 units: a name this much farther is e times less likely.
TEMPERATURE = 4.0
#: Lightness of a body (a vehicle): this quantile of its remaining pixels' L*, its lit part (step 4).
BODY_LIGHTNESS_QUANTILE = 0.75
#: The frame's median L* is mapped to this: the lightness (CIE L*) of a 15 % reflectance, a mid
#: value of the albedo of urban surfaces (roughly 0.10–0.20 in the urban-climate literature).
TONE_MEDIAN_L = 45.6
#: The frame's median-to-95th-percentile L* span is mapped to this (chosen on the tuning worlds).
TONE_SPAN = 22.4
#: Largest gain of that span. It only expands: flat light and haze narrow a frame's span, while a
#: wide one is mostly its content (white roofs, black tarmac), which no light should be read from.
TONE_MAX_GAIN = 1.25
#: A span this many times smaller or larger than TONE_SPAN is the content's, not the light's: gain 1.
TONE_PLAUSIBLE = 2.0
#: Clamp of the grey-world channel gains (tungsten light needs about ×3.5 on blue).
MIN_GAIN, MAX_GAIN = 1.0 / 6.0, 6.0
#: Chromaticity spreads of the near-neutral passes of :func:`grey_world_gains`.
GREY_SPREADS = (0.12, 0.06)
TOP = 3

ACHROMATIC = frozenset({Color.WHITE, Color.SILVER, Color.GRAY, Color.BLACK})
_NAMES: tuple[Color, ...] = tuple(Color)

# IEC 61966-2-1 (sRGB): decoding, primaries → CIE XYZ, D65 reference white.
_SRGB_TO_XYZ = np.array(
    [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]], dtype=np.float64
)
_D65 = np.array([0.95047, 1.0, 1.08883])
_LUMA = _SRGB_TO_XYZ[1]


def _decode(v: Floats) -> Floats:
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


_LINEAR = _decode(np.arange(256, dtype=np.float64) / 255.0)
_LINEAR32 = _LINEAR.astype(np.float32)


def linear_rgb(rgb: NDArray[np.uint8]) -> Floats:
    """uint8 sRGB (any shape …×3) → linear RGB in 0..1."""
    return np.asarray(_LINEAR[np.asarray(rgb, dtype=np.uint8)], dtype=np.float64)


def lab_from_linear(lin: Floats) -> Floats:
    """Linear RGB (…×3) → CIE L*a*b* (D65; L in 0..100)."""
    t = (lin @ _SRGB_TO_XYZ.T) / _D65
    d = 6.0 / 29.0
    f = np.where(t > d**3, np.cbrt(np.maximum(t, 0.0)), t / (3.0 * d * d) + 4.0 / 29.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]), 200.0 * (f[..., 1] - f[..., 2])], -1)


def rgb_to_lab(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """uint8 sRGB (any shape …×3) → float32 L*a*b*."""
    return lab_from_linear(linear_rgb(rgb)).astype(np.float32)


def grey_world_gains(frame: NDArray[np.uint8], stride: int = 16) -> Floats:
    """Von Kries gains (3,) on linear RGB that make the frame's near-neutral pixels grey on average.

    Each pass keeps the usable pixels (neither too dark nor clipped) whose chromaticity, with the
    gains so far applied, lies within :data:`GREY_SPREADS` of neutral (r, g, b shares of 1/3) —
    the frame's roads, pavements and grey roofs, not its lawns — and sets the gains that make
    their mean grey. The first pass starts from no correction; when nothing in the frame looks
    grey as it is (a strong cast, under 5 % of the sample near neutral) it starts from plain
    grey-world over every usable pixel instead. A pass that finds too few pixels keeps the
    previous gains. Gains keep the luminance of the mean and are clamped to
    [:data:`MIN_GAIN`, :data:`MAX_GAIN`].
    """
    lin = _LINEAR32[frame[::stride, ::stride]].reshape(-1, 3)  # float32: a mean needs no more
    usable = (lin @ _LUMA.astype(np.float32) > 0.005) & (lin.max(axis=1) < 0.98)
    enough = 0.05 * len(lin)
    if usable.sum() < enough:
        return np.ones(3)
    gains = np.ones(3)
    near = _near_neutral(lin, usable, gains, GREY_SPREADS[0])
    if near.sum() < enough:  # a strong cast: nothing looks grey as it is
        gains = _gains_of(_mean(lin, usable))
        near = _near_neutral(lin, usable, gains, GREY_SPREADS[0])
    for tighter in GREY_SPREADS[1:]:
        if near.sum() < enough:
            return gains
        gains = _gains_of(_mean(lin, near))
        near = _near_neutral(lin, usable, gains, tighter)
    return _gains_of(_mean(lin, near)) if near.sum() >= enough else gains


def _mean(lin: NDArray[np.float32], rows: NDArray[np.bool_]) -> Floats:
    return np.asarray(rows.astype(np.float32) @ lin / max(int(rows.sum()), 1), dtype=np.float64)


def _near_neutral(
    lin: NDArray[np.float32], usable: NDArray[np.bool_], gains: Floats, spread: float
) -> NDArray[np.bool_]:
    g = lin * gains.astype(np.float32)
    share = g / np.maximum(g.sum(axis=1, keepdims=True), 1e-9)
    return np.asarray(usable & (np.abs(share - 1.0 / 3.0).max(axis=1) < spread), dtype=np.bool_)


def _gains_of(mean: Floats) -> Floats:
    """Channel gains that turn the linear RGB ``mean`` into the grey of the same luminance."""
    return np.asarray(np.clip(mean @ _LUMA / np.maximum(mean, 1e-9), MIN_GAIN, MAX_GAIN), dtype=np.float64)


@dataclass(frozen=True)
class FrameTone:
    """The frame's lightness anchors: its median L* and its median-to-95th-percentile span."""

    median: float
    span: float

    @property
    def exposure(self) -> float:
        """The factor on L* + 16 (and on a*, b*) that takes the median to TONE_MEDIAN_L.

        Scaling linear RGB by k scales L* + 16, a* and b* by k^(1/3) above the CIELAB toe, so an
        exposure is undone exactly by this one factor.
        """
        return (TONE_MEDIAN_L + 16.0) / (self.median + 16.0)

    @property
    def gain(self) -> float:
        """TONE_SPAN / span (after the exposure), clamped to 1 … TONE_MAX_GAIN; 1 when the span is
        outside TONE_SPAN / TONE_PLAUSIBLE … TONE_SPAN · TONE_PLAUSIBLE, which says more about the
        content (a frame of lawn) than about the light."""
        ratio = TONE_SPAN / max(self.span * self.exposure, 1e-6)
        if not 1.0 / TONE_PLAUSIBLE <= ratio <= TONE_PLAUSIBLE:
            return 1.0
        return float(np.clip(ratio, 1.0, TONE_MAX_GAIN))

    def apply(self, lab: Floats) -> Floats:
        """L*a*b* (…×3) as in the reference light: the exposure undone, then L* stretched about the
        median by :attr:`gain`."""
        out = np.array(lab, dtype=np.float64, copy=True)
        e = self.exposure
        out[..., 0] = np.clip(TONE_MEDIAN_L + ((out[..., 0] + 16.0) * e - 16.0 - TONE_MEDIAN_L) * self.gain, 0.0, 100.0)
        out[..., 1:] *= e
        return out


def frame_tone(frame: NDArray[np.uint8], gains: Floats | None = None, stride: int = 8) -> FrameTone:
    """The :class:`FrameTone` of a frame (after its grey-world ``gains``, if given), from luminance only."""
    lin = _LINEAR32[frame[::stride, ::stride]].reshape(-1, 3)
    if gains is not None:
        lin = lin * gains.astype(np.float32)
    y = np.clip(lin @ _LUMA.astype(np.float32), 0.0, 1.0)
    d = 6.0 / 29.0
    f = np.where(y > d**3, np.cbrt(y), y / (3.0 * d * d) + 4.0 / 29.0)
    p50, p95 = _percentiles(116.0 * f - 16.0, (0.5, 0.95))
    return FrameTone(median=p50, span=p95 - p50)


def _percentiles(v: NDArray[np.floating], qs: tuple[float, ...]) -> list[float]:
    """``np.percentile`` (linear interpolation) of a 1-D array at the fractions ``qs``, by one partial sort."""
    n = len(v)
    if n == 0:
        return [0.0] * len(qs)
    pos = [q * (n - 1) for q in qs]
    lo = [int(np.floor(x)) for x in pos]
    hi = [min(i + 1, n - 1) for i in lo]
    part = np.partition(v, sorted(set(lo + hi)))
    return [float(part[a] + (part[b] - part[a]) * (x - a)) for a, b, x in zip(lo, hi, pos, strict=True)]


def _centroids() -> tuple[Floats, Floats, NDArray[np.intp], NDArray[np.intp]]:
    """ISCC–NBS centroids in L*a*b* sorted by vocabulary name; the start of each name's run."""
    names, rgb = srgb_table()
    lab = lab_from_linear(linear_rgb(rgb))
    vocab = np.array([_NAMES.index(vocabulary_name(n, float(v))) for n, v in zip(names, lab[:, 0], strict=True)])
    order = np.argsort(vocab, kind="stable")
    counts = np.bincount(vocab, minlength=len(_NAMES))
    assert (counts > 0).all(), "every vocabulary colour needs an ISCC–NBS centroid"
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
    lab = lab[order]
    return lab, np.hypot(lab[:, 1], lab[:, 2]), starts, order


_CENTROID_LAB, _CENTROID_C, _NAME_STARTS, _ = _centroids()
_IS_ACHROMATIC = np.array([c in ACHROMATIC for c in _NAMES])


def delta_e94(lab: Floats, ref: Floats, ref_chroma: Floats) -> Floats:
    """CIE94 ΔE between K samples and M references (K×M), the references' chroma weighting, k_L = K_L.

    The samples' a*, b* are first *relit* to each reference's lightness: scaling linear RGB by k
    scales L* + 16, a* and b* alike by k^(1/3) (exactly, above the CIELAB linear toe), so
    (a*, b*) · (L*_ref + 16) / (L* + 16) is the sample's chroma and hue as they would be at the
    reference's lightness — shade and sun then change only the (half-weighted) lightness term.
    The factor is clamped to [1 / RELIGHT_MAX, RELIGHT_MAX] so that dark pixels' noise is not blown up.
    """
    lab32, ref32 = lab.astype(np.float32), ref.astype(np.float32)
    rc = ref_chroma.astype(np.float32)[None, :]
    c1 = np.hypot(lab32[:, 1], lab32[:, 2])[:, None]
    dl = lab32[:, None, 0] - ref32[None, :, 0]
    k = np.clip((ref32[None, :, 0] + 16.0) / (lab32[:, None, 0] + 16.0), 1.0 / RELIGHT_MAX, RELIGHT_MAX)
    dc = k * c1 - rc
    # ΔH² = Δa² + Δb² − ΔC² = 2k (C1 C2 − a1 a2 − b1 b2) for the relit sample: one matrix product
    dh2 = 2.0 * k * np.maximum(c1 * rc - lab32[:, 1:] @ ref32[:, 1:].T, 0.0)
    sc = 1.0 + 0.045 * rc
    sh = 1.0 + 0.015 * rc
    return np.asarray(np.sqrt((dl / K_L) ** 2 + (dc / sc) ** 2 + dh2 / (sh * sh)), dtype=np.float64)


@dataclass(frozen=True)
class Naming:
    """The colour of K objects: names, probabilities and the L*a*b* they were read from."""

    names: list[Color]
    confidence: Floats  # K: probability of the name
    top: list[tuple[tuple[Color, float], ...]]  # K: the TOP most likely names with their probabilities
    representative: NDArray[np.float32]  # K×3 L*a*b* the names were given to
    samples: NDArray[np.float32]  # K×S×3 L*a*b* of every sample (normalised)
    chromatic: NDArray[np.bool_]  # K


def _masked_quantiles(lab: Floats, sel: NDArray[np.bool_], lightness_quantile: Floats) -> Floats:
    """Per object (K×S×3, K×S mask, K quantiles): that quantile of the selected L*, the median of a*, b*."""
    k = len(lab)
    count = sel.sum(axis=1)
    rows = np.arange(k)
    out = np.empty((k, 3))
    mid = (count - 1) // 2
    upper = np.floor(lightness_quantile * (count - 1) + 0.5).astype(np.intp)
    for c, at in ((0, np.where(lightness_quantile == 0.5, mid, upper)), (1, mid), (2, mid)):  # channels, not pixels
        v = np.sort(np.where(sel, lab[..., c], np.inf), axis=1)
        out[:, c] = v[rows, np.maximum(at, 0)]
    return out


def representative(lab: Floats, lightness_quantile: Floats | float = 0.5) -> tuple[Floats, NDArray[np.bool_], Floats]:
    """K×S×3 L*a*b* → K×3 representative colours, K chromatic flags, K kind certainties in [0, 1].

    Steps 3 and 4 of the module; ``lightness_quantile`` per object (0.5: the median, for bodies
    :data:`BODY_LIGHTNESS_QUANTILE`). The certainty is how far the fraction of surely coloured pixels
    is from :data:`CHROMATIC_FRACTION`, relative to the room on that side (0 at the threshold,
    1 when all or none of the pixels are coloured).
    """
    light = lab[..., 0]
    chroma = np.hypot(lab[..., 1], lab[..., 2])
    ref = np.sort(light, axis=1)[:, (3 * (light.shape[1] - 1)) // 4, None]  # the bright quartile
    neutral = chroma < CHROMA_LOW
    keep = ~(neutral & ((light < ref - GLASS_DROP) | (light > ref + SPECULAR_RISE)))
    too_few = keep.sum(axis=1) < max(1, lab.shape[1] // 4)
    keep[too_few] = True
    coloured = (keep & (chroma >= CHROMA_HIGH)).sum(axis=1) / keep.sum(axis=1)
    chromatic = coloured >= CHROMATIC_FRACTION
    room = np.where(chromatic, 1.0 - CHROMATIC_FRACTION, CHROMATIC_FRACTION)
    certainty = np.clip(np.abs(coloured - CHROMATIC_FRACTION) / np.maximum(room, 1e-9), 0.0, 1.0)
    sel = np.where(chromatic[:, None], keep & (chroma >= CHROMA_LOW), keep)
    q = np.broadcast_to(np.asarray(lightness_quantile, dtype=np.float64), (len(lab),))
    return _masked_quantiles(lab, sel, q), chromatic, certainty


def name_distances(rep: Floats, chromatic: NDArray[np.bool_], certainty: Floats | None = None) -> Floats:
    """K×|Color| ΔE*94 from each colour to each vocabulary name: its nearest centroid, plus
    KIND_PENALTY × certainty for a name of the other kind (certainty 1 when not given)."""
    d = delta_e94(rep, _CENTROID_LAB, _CENTROID_C)
    per_name = np.minimum.reduceat(d, _NAME_STARTS, axis=1)
    wrong_kind = _IS_ACHROMATIC[None, :] == chromatic[:, None]
    sure = np.ones(len(rep)) if certainty is None else certainty
    return np.asarray(per_name + KIND_PENALTY * sure[:, None] * wrong_kind, dtype=np.float64)


def probabilities(distances: Floats) -> Floats:
    """softmax(−ΔE / TEMPERATURE) per row."""
    z = -(distances - distances.min(axis=1, keepdims=True)) / TEMPERATURE
    e = np.exp(z)
    return np.asarray(e / e.sum(axis=1, keepdims=True), dtype=np.float64)


def name_samples(
    rgb: NDArray[np.uint8],
    gains: Floats | None = None,
    tone: FrameTone | None = None,
    lightness_quantile: Floats | float = 0.5,
) -> Naming:
    """K×S×3 sRGB samples (and the frame's grey-world gains and tone, if known) → their :class:`Naming`.

    ``lightness_quantile``: per object, 0.5 or :data:`BODY_LIGHTNESS_QUANTILE` for bodies (step 4).
    """
    k, s = rgb.shape[:2]
    lin = linear_rgb(rgb)
    if gains is not None:
        lin = np.clip(lin * gains, 0.0, 1.0)
    lab = lab_from_linear(lin)
    if tone is not None:
        lab = tone.apply(lab)
    if s == 0:
        rep, chromatic, certainty = np.zeros((k, 3)), np.zeros(k, dtype=bool), np.ones(k)
    else:
        rep, chromatic, certainty = representative(lab, lightness_quantile)
    p = probabilities(name_distances(rep, chromatic, certainty))
    order = np.argsort(-p, axis=1, kind="stable")[:, :TOP]
    rows = np.arange(k)[:, None]
    top_p = np.round(p[rows, order], 4)
    top = [
        tuple(zip([_NAMES[j] for j in o], tp, strict=True))
        for o, tp in zip(order.tolist(), top_p.tolist(), strict=True)
    ]
    return Naming(
        names=[t[0][0] for t in top],
        confidence=np.asarray(top_p[:, 0], dtype=np.float64),
        top=top,
        representative=rep.astype(np.float32),
        samples=lab.astype(np.float32),
        chromatic=chromatic,
    )


def name_pixels(
    rgb_pixels: NDArray[np.uint8],
    gains: Floats | None = None,
    tone: FrameTone | None = None,
    lightness_quantile: float = 0.5,
) -> Naming | None:
    """The :class:`Naming` of one object from its sRGB pixels (N×3); None without pixels."""
    if len(rgb_pixels) == 0:
        return None
    return name_samples(np.asarray(rgb_pixels, dtype=np.uint8)[None, :, :], gains, tone, lightness_quantile)
