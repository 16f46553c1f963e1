"""Render styles: coherent looks for the orthophoto (``--style``).

A style is data, not code: sun, shadows, materials, colour cast and sensor parameters that the
painter reads. Naming a style picks all of them together, so a world looks like one photograph
taken on one day by one camera, not a random mix.

The defaults of :class:`RenderStyle` are the ``classic`` look exactly (today's constants, every
extra effect off), so ``classic`` keeps the bytes of worlds generated before there were styles.
An effect is off when its parameter is ``None`` or ``0``; the painter then takes the old code path
and draws no extra random numbers.

``dusk`` is the held-out style (see :mod:`services.simulator.synth.combos`): nothing may be tuned on
it, including the perception stack.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.errors import ConfigError

#: The look (or writer) of worlds generated before there was a choice; defaults stay byte-identical.
DEFAULT_STYLE = "classic"

RGB = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class RenderStyle:
    """One look of the orthophoto; every field is read by the painter or its helper modules.

    Sun and shadows (:mod:`~services.simulator.synth.light`):

    :property sun_azimuth_deg: Compass bearing the sunlight comes from (180 = from the south). ``None``
        is the classic per-block draw: from about 200° ± 15°, shadow length 0.45–0.7 m per metre.
    :property sun_elevation_deg: Sun height above the horizon; a shadow is ``height / tan(elevation)`` long.
    :property sun_jitter_deg: Per-block spread of the azimuth (the elevation gets a third of it).
    :property shadow_darkness: Light left in the shadow of vehicles, buildings and trees (0 black, 1 none).
    :property shadow_softness: Multiplies the penumbra blur (classic 0.12 m + 0.4 px).
    :property shadow_tint: Per-channel multiplier of the shadowed colour (skylight is blue); ``None`` grey.
    :property tree_crown_base: Where a crown starts, as a fraction of the tree's height: its shadow is
        cast from there up, plus a trunk. 0 is the classic shadow, one band from the footprint.
    :property facet_ambient: Share of diffuse light in the Lambert shading of roof facets; ``None`` is the
        classic linear shading (±28 % by the facet's horizontal normal against the sun).
    :property roof_pitch_deg: Slope of gable and hip facets in the Lambert shading.

    Materials (:mod:`~services.simulator.synth.materials`):

    :property roof_tones: Draw a roof from a spread of real tones per colour name (clay, slate...).
    :property car_detail: Body shading by the sun, metallic highlights, windscreen glare, rear windows.
    :property canopy_scale: A tree's painted canopy radius is scaled by U(lo, hi): crowns overhang roofs,
        drives and cars (the scene, hence the ground truth, is unchanged).
    :property canopy_blobs: How many lit leaf clusters a crown gets, U[lo, hi).
    :property grass_rgb: Base colour of open ground.
    :property grass_texture: Amplitude of grass clumps and dry patches; 0 is the classic texture only.
    :property surface_texture: Amplitude of gravel, paving and asphalt grain on drives, yards and lots.
    :property road_wear: Amplitude of patched, cracked asphalt and worn markings on the carriageway.
    :property kerb_rgb: Colour of the kerb line where pavement meets carriageway; ``None`` draws none.

    Road colours for the road painter (``Painter._roads``, being rewritten for curved roads; it reads
    these once it is ready, so they already travel with each style):

    :property asphalt_rgb: Side-road carriageway.
    :property main_asphalt_rgb: Main-road carriageway.
    :property pavement_rgb: Footway slabs.
    :property marking_rgb: Centre and lane lines.
    :property edge_marking_rgb: Lines along the kerb (UK yellow lines); ``None`` draws none.

    Camera (:mod:`~services.simulator.synth.camera`):

    :property white_balance: Per-channel gain (R, G, B): the colour cast.
    :property exposure: Overall gain.
    :property contrast: Gain of luminance about mid-grey.
    :property saturation: Gain of chroma (1 unchanged).
    :property vignette: Darkening of the corners (0 none, 0.3 strong).
    :property grain: Amplitude of the 2.5 px luminance texture.
    :property blur_px: Gaussian sigma of the lens blur, in pixels.
    :property noise_sigma: Sensor noise (grey levels, per channel).
    :property jpeg_quality: JPEG round-trip at this quality (``cv2.imencode``); ``None`` none.
    :property suggested_mpp: Ground sampling the look was made for, 0.1–0.2 m/px; the dataset's ``mpp``
        argument always wins, this is a note for people choosing one.
    """

    name: str
    #: One line for people (``geonav world generate --help``, the gallery).
    summary: str
    sun_azimuth_deg: float | None = None
    sun_elevation_deg: float = 45.0
    sun_jitter_deg: float = 0.0
    shadow_darkness: tuple[float, float, float] = (0.62, 0.55, 0.6)
    shadow_softness: float = 1.0
    shadow_tint: RGB | None = None
    tree_crown_base: float = 0.0
    facet_ambient: float | None = None
    roof_pitch_deg: float = 35.0
    roof_tones: bool = False
    car_detail: bool = False
    canopy_scale: tuple[float, float] = (1.0, 1.0)
    canopy_blobs: tuple[int, int] = (5, 10)
    grass_rgb: RGB = (92.0, 120.0, 64.0)
    grass_texture: float = 0.0
    surface_texture: float = 0.0
    road_wear: float = 0.0
    kerb_rgb: RGB | None = None
    asphalt_rgb: RGB = (80.0, 81.0, 84.0)
    main_asphalt_rgb: RGB = (66.0, 67.0, 70.0)
    pavement_rgb: RGB = (168.0, 166.0, 158.0)
    marking_rgb: RGB = (226.0, 226.0, 214.0)
    edge_marking_rgb: RGB | None = None
    white_balance: RGB = (1.0, 1.0, 1.0)
    exposure: float = 1.0
    contrast: float = 1.0
    saturation: float = 1.0
    vignette: float = 0.0
    grain: float = 0.05
    blur_px: float = 0.55
    noise_sigma: float = 3.2
    jpeg_quality: int | None = None
    suggested_mpp: float | None = None

    def __post_init__(self) -> None:
        assert 0.0 < self.sun_elevation_deg < 90.0, f"{self.name}: sun_elevation_deg must be in (0, 90)"
        assert all(0.0 <= d <= 1.0 for d in self.shadow_darkness), f"{self.name}: shadow_darkness in [0, 1]"
        assert self.jpeg_quality is None or 1 <= self.jpeg_quality <= 100, f"{self.name}: jpeg_quality in 1..100"
        assert self.suggested_mpp is None or 0.1 <= self.suggested_mpp <= 0.2, f"{self.name}: mpp in 0.1..0.2"
        assert self.canopy_blobs[0] < self.canopy_blobs[1], f"{self.name}: canopy_blobs is [lo, hi)"

    @property
    def classic_sun(self) -> bool:
        """True when the sun is the classic per-block draw (no azimuth given)."""
        return self.sun_azimuth_deg is None


CLASSIC = RenderStyle("classic", "the original look: mid-morning sun from the south-west, mild texture")

SUMMER = RenderStyle(
    "summer",
    "midsummer noon: high sun from the south, hard short shadows, saturated, dry grass, light JPEG",
    sun_azimuth_deg=172.0,
    sun_elevation_deg=63.0,
    sun_jitter_deg=12.0,
    shadow_darkness=(0.42, 0.38, 0.45),
    shadow_softness=0.5,
    shadow_tint=(0.9, 0.96, 1.12),
    tree_crown_base=0.35,
    facet_ambient=0.35,
    roof_tones=True,
    car_detail=True,
    canopy_scale=(1.0, 1.12),
    canopy_blobs=(7, 12),
    grass_rgb=(104.0, 122.0, 62.0),
    grass_texture=1.0,
    surface_texture=1.0,
    road_wear=0.8,
    kerb_rgb=(196.0, 194.0, 186.0),
    edge_marking_rgb=(222.0, 184.0, 60.0),
    white_balance=(1.02, 1.0, 0.97),
    exposure=1.04,
    contrast=1.1,
    saturation=1.15,
    grain=0.04,
    blur_px=0.5,
    noise_sigma=2.4,
    jpeg_quality=88,
    suggested_mpp=0.15,
)

OVERCAST = RenderStyle(
    "overcast",
    "grey sky: diffuse light, faint soft shadows, flat contrast, cool cast, a soft and noisy sensor",
    sun_azimuth_deg=150.0,
    sun_elevation_deg=50.0,
    sun_jitter_deg=25.0,
    shadow_darkness=(0.8, 0.8, 0.84),
    shadow_softness=5.0,
    tree_crown_base=0.35,
    facet_ambient=0.82,
    roof_tones=True,
    car_detail=True,
    canopy_scale=(1.0, 1.08),
    canopy_blobs=(5, 9),
    grass_rgb=(80.0, 112.0, 66.0),
    grass_texture=0.8,
    surface_texture=0.9,
    road_wear=1.0,
    kerb_rgb=(170.0, 170.0, 166.0),
    white_balance=(0.95, 1.0, 1.07),
    exposure=0.96,
    contrast=0.8,
    saturation=0.78,
    vignette=0.12,
    grain=0.06,
    blur_px=0.85,
    noise_sigma=4.6,
    jpeg_quality=78,
    suggested_mpp=0.2,
)

#: Held out: build it, look at it, never tune anything on it.
DUSK = RenderStyle(
    "dusk",
    "summer evening: low sun from the west, long shadows to the east, warm light, bluish shade",
    sun_azimuth_deg=268.0,
    sun_elevation_deg=15.0,
    sun_jitter_deg=6.0,
    shadow_darkness=(0.5, 0.44, 0.5),
    shadow_softness=1.4,
    shadow_tint=(0.82, 0.95, 1.22),
    tree_crown_base=0.35,
    facet_ambient=0.45,
    roof_tones=True,
    car_detail=True,
    canopy_scale=(1.0, 1.1),
    canopy_blobs=(6, 11),
    grass_rgb=(96.0, 114.0, 60.0),
    grass_texture=0.9,
    surface_texture=0.9,
    road_wear=0.7,
    kerb_rgb=(186.0, 180.0, 168.0),
    edge_marking_rgb=(214.0, 176.0, 64.0),
    white_balance=(1.14, 0.99, 0.8),
    exposure=0.84,
    contrast=1.06,
    saturation=1.04,
    vignette=0.22,
    grain=0.05,
    blur_px=0.65,
    noise_sigma=4.0,
    jpeg_quality=84,
    suggested_mpp=0.2,
)

STYLES: dict[str, RenderStyle] = {s.name: s for s in (CLASSIC, SUMMER, OVERCAST, DUSK)}


def style_named(name: str) -> RenderStyle:
    try:
        return STYLES[name]
    except KeyError:
        known = ", ".join(sorted(STYLES))
        raise ConfigError(f"unknown render style {name!r} (known: {known})") from None
