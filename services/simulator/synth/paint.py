"""Painting a :class:`Scene` into an orthophoto that looks like aerial imagery, not a label map.

Layers, bottom up: textured ground; parks (mowing stripes, paths, ponds); pavements and asphalt
with lane markings and a zebra crossing; parking lots with bay lines; driveways; vehicle shadows
and vehicles (body, glass, roof); building shadows and roofs (gable/hip facets lit by the sun,
ridges, chimneys, solar panels, flat roofs with parapets and plant, corrugated warehouse bays);
tree shadows and canopies (which hide some cars). Then a luminance texture, a per-block white
balance, a slight blur (lens) and sensor noise. Every base colour is jittered per object.

Geometry: raster pixel (col, row) is centred at world (x_min + col/ppm, y_max − row/ppm), the
convention of :func:`shared.geometry.crop_affine`; polygons are drawn with 3 fractional bits.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from shapely import LineString
from shapely.ops import substring, unary_union

from services.simulator.synth import camera, light, materials, palette
from services.simulator.synth.scene import Road, Scene, SceneObject
from services.simulator.synth.styles import DEFAULT_STYLE, RenderStyle, style_named
from shared.schemas.vocab import Color, ObjectClass

SHIFT = 3
F = float(1 << SHIFT)
Canvas = NDArray[np.float32]
Pts = Sequence[tuple[float, float]]

GRASS = (92, 120, 64)
LAWN = (86, 128, 60)
PAVEMENT = (168, 166, 158)
ASPHALT = (80, 81, 84)
MAIN_ASPHALT = (66, 67, 70)
LOT_ASPHALT = (92, 92, 94)
YARD = (148, 146, 138)
PAINT = (226, 226, 214)
GLASS = (30, 34, 42)
PATH = (176, 160, 132)
DECOR_ORDER = {"Hardstanding": 0, "Garden": 1, "FrontGarden": 1, "Patio": 2, "Driveway": 3}
POND = (58, 88, 84)
BUS_LANE = (150, 64, 58)
CORRUGATION_PITCH = 14.0  # degrees, for the Lambert shading of warehouse bays


class Painter:
    def __init__(self, scene: Scene, ppm: float, seed: int, style: RenderStyle) -> None:
        self.scene = scene
        self.style = style
        self.ppm = ppm
        self.seed = seed
        b = scene.bounds
        self.w = round(b.width * ppm)
        self.h = round(b.height * ppm)
        rng = np.random.default_rng([seed, 0xC0FFEE])
        self.sun = light.sun_for(style, rng)
        self.shadow_dir = self.sun.shadow_dir
        self.shadow_k = self.sun.shadow_k  # shadow length per metre of height
        self.tint = rng.uniform(0.95, 1.05, size=3).astype(np.float32)
        self.global_rng = rng

    # --- coordinates -------------------------------------------------------------------------

    def px(self, pts: Iterable[tuple[float, float]]) -> NDArray[np.int32]:
        b = self.scene.bounds
        arr = np.asarray(list(pts), dtype=np.float64)
        out = np.empty_like(arr)
        out[:, 0] = (arr[:, 0] - b.x_min) * self.ppm * F
        out[:, 1] = (b.y_max - arr[:, 1]) * self.ppm * F
        return np.round(out).astype(np.int32)

    def fill(self, img: NDArray[np.float32], pts: Pts, color: Sequence[float] | NDArray[np.float32] | float) -> None:
        value = float(color) if isinstance(color, (int, float)) else tuple(float(c) for c in color)
        cv2.fillPoly(img, [self.px(pts)], value, lineType=cv2.LINE_AA, shift=SHIFT)

    def line(
        self, img: Canvas, pts: Pts, color: Sequence[float] | NDArray[np.float32], width_m: float, closed: bool = False
    ) -> None:
        t = max(1, round(width_m * self.ppm))
        cv2.polylines(img, [self.px(pts)], closed, tuple(float(c) for c in color), t, cv2.LINE_AA, SHIFT)

    def rng_for(self, obj: SceneObject) -> np.random.Generator:
        key = obj.id if obj.id >= 0 else 10_000_000 - obj.id  # decor has negative ids
        return np.random.default_rng([self.seed, 7, key])

    def noise(self, cell_px: float, rng: np.random.Generator) -> NDArray[np.float32]:
        """Smooth value noise in [-1, 1] with features of about ``cell_px`` pixels."""
        return materials.value_noise(self.h, self.w, cell_px, rng)

    # --- entry point -------------------------------------------------------------------------

    def paint(self) -> NDArray[np.uint8]:
        rng = self.global_rng
        img = np.empty((self.h, self.w, 3), dtype=np.float32)
        img[:] = self.style.grass_rgb
        coarse = self.noise(90.0, rng)
        mid = self.noise(18.0, rng)
        img *= (1.0 + 0.10 * coarse + 0.05 * mid)[..., None]
        img[..., 0] += 14.0 * np.maximum(coarse, 0.0)  # dry patches: browner
        if self.style.grass_texture > 0.0:
            materials.grass(img, self.style, np.random.default_rng([self.seed, 0x6A55]), self.ppm)
        objs = self.scene.objects
        by_class: dict[ObjectClass, list[SceneObject]] = {}
        for o in objs:
            by_class.setdefault(o.object_class, []).append(o)
        for o in by_class.get(ObjectClass.GROUND, []):
            self._park(img, o)
        before = img.copy() if self.style.road_wear > 0.0 else None
        self._roads(img)
        if before is not None:
            materials.road_wear(before, img, self.style, np.random.default_rng([self.seed, 0x0AD5]), self.ppm)
        for o in sorted(self.scene.decor, key=lambda d: (DECOR_ORDER.get(d.object_type, 9), -d.id)):
            self._decor(img, o)
        for o in by_class.get(ObjectClass.PARKING_LOT, []):
            self._lot(img, o)
        vehicles = by_class.get(ObjectClass.CAR, []) + by_class.get(ObjectClass.VAN_TRUCK, [])
        dark_vehicle, dark_building, dark_tree = self.style.shadow_darkness
        self._shadows(img, vehicles, dark_vehicle)
        for o in vehicles:
            self._vehicle(img, o)
        buildings = by_class.get(ObjectClass.BUILDING, [])
        self._shadows(img, buildings, dark_building)
        for o in buildings:
            self._building(img, o)
        trees = by_class.get(ObjectClass.TREE_VEGETATION, [])
        self._shadows(img, trees, dark_tree, keep_footprint=False, crown=self.style.tree_crown_base)
        for o in trees:
            self._tree(img, o)
        return self._finish(img, rng)

    # --- ground layers -----------------------------------------------------------------------

    def _park(self, img: Canvas, o: SceneObject) -> None:
        rng = self.rng_for(o)
        base = np.array(LAWN, np.float32) * rng.uniform(0.92, 1.06, 3).astype(np.float32)
        mask = np.zeros((self.h, self.w), np.uint8)
        cv2.fillPoly(mask, [self.px(o.polygon)], 255, shift=SHIFT)
        ys, xs = np.nonzero(mask)
        if len(ys) == 0:
            return
        # Mowing stripes: 5 m bands, alternately lighter and darker, along a random direction.
        a = float(rng.uniform(0, math.pi))
        proj = (xs * math.cos(a) + ys * math.sin(a)) / (5.0 * self.ppm)
        stripe = np.where((proj.astype(np.int64) % 2) == 0, 1.05, 0.95).astype(np.float32)
        img[ys, xs] = (
            base[None, :] * stripe[:, None] * (0.95 + 0.1 * (img[ys, xs, 1:2] / self.style.grass_rgb[1] - 1.0) + 0.05)
        )
        for path in _style_list(o, "paths"):
            self.line(img, path, PATH, 2.5)
        pond = o.style.get("pond")
        if isinstance(pond, tuple):
            px, py, rx, ry, ang = (float(v) for v in pond)
            c = self.px([(px, py)])[0]
            axes = (round(rx * self.ppm * F), round(ry * self.ppm * F))
            cv2.ellipse(img, (int(c[0]), int(c[1])), axes, -math.degrees(ang), 0, 360, POND, -1, cv2.LINE_AA, SHIFT)

    def _roads(self, img: Canvas) -> None:
        roads = self.scene.roads
        for r in roads:
            assert r.obj is not None
            self.fill(img, self._band(r, r.half() + 2.0), PAVEMENT)
            self._kerb_joints(img, r)
        for r in roads:
            self.fill(img, self._band(r, r.half()), MAIN_ASPHALT if r.main else ASPHALT)
        for r in roads:
            self._markings(img, r)

    def _band(self, r: Road, half: float) -> list[tuple[float, float]]:
        if r.centreline:  # a polyline street (with its turning head) or a roundabout's disc
            return [(float(x), float(y)) for x, y in r.footprint(half - r.half()).exterior.coords[:-1]]
        if r.axis == "h":
            return [(r.lo, r.center - half), (r.hi, r.center - half), (r.hi, r.center + half), (r.lo, r.center + half)]
        return [(r.center - half, r.lo), (r.center + half, r.lo), (r.center + half, r.hi), (r.center - half, r.hi)]

    def _kerb_joints(self, img: Canvas, r: Road) -> None:
        """Paving-slab joints on the pavement: faint lines every 2.7 m."""
        dark = tuple(c * 0.9 for c in PAVEMENT)
        if r.centreline:
            return  # joints follow straight kerbs only
        s = r.lo
        while s < r.hi:
            for sign in (-1.0, 1.0):
                a, b = r.half() * sign, (r.half() + 2.0) * sign
                seg = (
                    [(s, r.center + a), (s, r.center + b)] if r.axis == "h" else [(r.center + a, s), (r.center + b, s)]
                )
                self.line(img, seg, dark, 0.1)
            s += 0.9 * 3

    def _markings(self, img: Canvas, r: Road) -> None:
        if r.centreline:
            self._curve_markings(img, r)
            return
        crossings = [c for o in self.scene.roads if (c := r.crosses(o)) is not None]
        stops = [(c.x if r.axis == "h" else c.y) for c in crossings]
        half_cross = {id(o): o.half() + 2.0 for o in self.scene.roads}
        clear = max(half_cross.values()) + 1.5

        def free(s: float) -> bool:
            return all(abs(s - t) > clear for t in stops)

        def seg(s0: float, s1: float, off: float) -> list[tuple[float, float]]:
            if r.axis == "h":
                return [(s0, r.center + off), (s1, r.center + off)]
            return [(r.center + off, s0), (r.center + off, s1)]

        dash, gap = (4.0, 5.0) if r.main else (3.0, 6.0)
        s = r.lo
        while s < r.hi:
            if free(s) and free(s + dash):
                self.line(img, seg(s, s + dash, 0.0), PAINT, 0.15)
            s += dash + gap
        if r.main:
            s = r.lo
            while s < r.hi:
                if free(s) and free(s + 6.0):
                    for off in (r.half() - 0.4, -(r.half() - 0.4)):
                        self.line(img, seg(s, s + 6.0, off), PAINT, 0.12)
                s += 6.0
            if stops:  # a zebra crossing next to the first junction
                t = stops[0] + clear + 3.0
                for k in range(int(r.width / 1.0)):
                    off = -r.half() + 0.5 + k * 1.0
                    if k % 2 == 0:
                        self.line(img, seg(t, t + 3.0, off), PAINT, 0.5)

    def _curve_markings(self, img: Canvas, r: Road) -> None:
        """Markings of a polyline road: a dashed centre line along the curve, clear of junctions;
        edge lines and bus lanes on a main road; a roundabout's island and give-way ring."""
        if r.kind == "roundabout":
            x, y = r.centreline[0]
            island = r.radius - r.width
            self.line(img, _circle(x, y, r.radius - r.width / 2.0, 48), PAINT, 0.12, closed=True)
            self.fill(img, _circle(x, y, island + 0.4, 32), PAVEMENT)
            self.fill(img, _circle(x, y, island, 32), LAWN)
            return
        others = [o.footprint(1.5) for o in self.scene.roads if o is not r]
        near = unary_union(others) if others else None
        line = LineString(r.line())
        end = line.length - (r.head + 1.0 if r.head else 0.0)

        def along(s0: float, s1: float, off: float) -> list[tuple[float, float]]:
            piece = substring(line, s0, s1)
            if off:
                piece = piece.offset_curve(off)
            if not isinstance(piece, LineString):  # an offset that folds splits: keep the longest part
                piece = max(getattr(piece, "geoms", [LineString()]), key=lambda g: g.length)
            return [(float(px), float(py)) for px, py in piece.coords]

        def free(s: float) -> bool:
            return near is None or not near.contains(line.interpolate(s))

        dash, gap = (4.0, 5.0) if r.main else (3.0, 6.0)
        s = 0.0
        while s + dash < end:
            if free(s) and free(s + dash):
                self.line(img, along(s, s + dash, 0.0), PAINT, 0.15)
            s += dash + gap
        if not r.main:
            return
        bus = bool(r.obj is not None and r.obj.style.get("bus_lane"))
        s = 0.0
        while s + 6.0 < end:
            if free(s) and free(s + 6.0):
                for sign in (1.0, -1.0):
                    self.line(img, along(s, s + 6.0, sign * (r.half() - 0.4)), PAINT, 0.12)
                    if bus:  # a red-surfaced lane inside each kerb, a solid line on its inner edge
                        self.line(img, along(s, s + 6.0, sign * (r.half() - 1.9)), BUS_LANE, 2.6)
                        self.line(img, along(s, s + 6.0, sign * (r.half() - 3.3)), PAINT, 0.25)
            s += 6.0

    def _lot(self, img: Canvas, o: SceneObject) -> None:
        rng = self.rng_for(o)
        yard = bool(o.style.get("yard"))
        base = np.array(YARD if yard else LOT_ASPHALT, np.float32) * rng.uniform(0.93, 1.07, 3).astype(np.float32)
        self.fill(img, o.polygon, base)
        self._surface(img, o, "gravel" if yard else "asphalt", rng)
        self.line(img, o.polygon, tuple(base * 0.8), 0.4, closed=True)
        for bay in _style_list(o, "bays"):
            self.line(img, [bay[1], bay[2]], PAINT, 0.12)
            self.line(img, [bay[3], bay[0]], PAINT, 0.12)

    def _decor(self, img: Canvas, o: SceneObject) -> None:
        rng = self.rng_for(o)
        kind = o.object_type
        if kind == "Hardstanding":
            concrete = np.array((138, 136, 128), np.float32) * rng.uniform(0.95, 1.05, 3).astype(np.float32)
            self.fill(img, o.polygon, concrete)
            self._surface(img, o, "asphalt", rng)
        elif kind == "Garden":
            lawn = (
                np.array(LAWN, np.float32)
                * rng.uniform(0.9, 1.05, 3).astype(np.float32)
                * float(rng.uniform(0.85, 1.05))
            )
            self.fill(img, o.polygon, lawn)
            self.line(img, o.polygon, (96, 80, 62), 0.2, closed=True)  # fences
        elif kind == "FrontGarden":
            front = (140, 132, 118) if rng.random() < 0.35 else LAWN
            self.fill(img, o.polygon, np.array(front, np.float32) * float(rng.uniform(0.88, 1.1)))
            if front != LAWN:
                self._surface(img, o, "gravel", rng)
        elif kind == "Patio":
            self.fill(img, o.polygon, np.array((158, 150, 136), np.float32) * float(rng.uniform(0.85, 1.1)))
            self._surface(img, o, "paving", rng)
        else:  # driveway
            gravel = rng.random() < 0.5
            paving = (150, 140, 124) if gravel else (124, 122, 118)
            self.fill(img, o.polygon, np.array(paving, np.float32) * float(rng.uniform(0.9, 1.1)))
            self._surface(img, o, "gravel" if gravel else "paving", rng)

    def _surface(self, img: Canvas, o: SceneObject, kind: str, rng: np.random.Generator) -> None:
        """The style's texture of ``kind`` over an object's footprint (nothing when the style has none)."""
        if self.style.surface_texture <= 0.0:
            return
        pts = self.px(o.polygon)
        x0, y0 = np.maximum(pts.min(axis=0) >> SHIFT, 0)
        x1, y1 = np.minimum((pts.max(axis=0) >> SHIFT) + 2, (self.w, self.h))
        if x1 <= x0 or y1 <= y0:
            return
        weight = np.zeros((int(y1 - y0), int(x1 - x0)), np.float32)
        local = pts - np.array([x0 << SHIFT, y0 << SHIFT], np.int32)
        cv2.fillPoly(weight, [local], 1.0, lineType=cv2.LINE_AA, shift=SHIFT)
        region = img[y0:y1, x0:x1]
        materials.surface(region, weight, kind, self.style.surface_texture, rng, self.ppm)

    # --- shadows ---------------------------------------------------------------------------

    def _shadows(
        self, img: Canvas, objs: Sequence[SceneObject], darkness: float, keep_footprint: bool = True, crown: float = 0.0
    ) -> None:
        if not objs:
            return
        sigma = self.style.shadow_softness * (0.6 * self.ppm / 5.0) + 0.4
        soft = light.shadow_map(self.px, (self.h, self.w), objs, self.sun, darkness, sigma, keep_footprint, crown)
        light.apply_shade(img, soft, darkness, self.style.shadow_tint)

    # --- vehicles ---------------------------------------------------------------------------

    def _local(self, o: SceneObject, pts: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
        cx, cy = o.position
        c, s = math.cos(o.yaw), math.sin(o.yaw)
        return [(cx + u * c - v * s, cy + u * s + v * c) for u, v in pts]

    def _dims(self, o: SceneObject) -> tuple[float, float]:
        (x0, y0), (x1, y1), (x2, y2) = o.polygon[0], o.polygon[1], o.polygon[2]
        return math.hypot(x1 - x0, y1 - y0), math.hypot(x2 - x1, y2 - y1)

    def _vehicle(self, img: Canvas, o: SceneObject) -> None:
        rng = self.rng_for(o)
        length, width = self._dims(o)
        hl, hw = length / 2.0, width / 2.0
        color = Color(str(o.attributes.get("color", "white")))
        body = np.array(palette.PAINT_RGB[color], np.float32)
        body = np.clip(body * rng.uniform(0.92, 1.08, 3) * float(rng.uniform(0.88, 1.1)) + rng.normal(0, 6, 3), 0, 255)
        ch = min(0.35, hw * 0.45)
        outline = [(hl, hw - ch), (hl - ch, hw), (-hl + ch, hw), (-hl, hw - ch)]
        outline += [(-hl, -hw + ch), (-hl + ch, -hw), (hl - ch, -hw), (hl, -hw + ch)]
        self.fill(img, self._local(o, outline), body * 0.82)
        inset = 0.12
        self.fill(img, self._local(o, _rect(hl - inset, -hl + inset, hw - inset, -hw + inset)), body)
        kind = o.object_type
        glass = np.array(GLASS, np.float32) * float(rng.uniform(0.85, 1.3))
        if self.style.car_detail:
            _, left = self._axes(o)
            gains = (self._gain(left, 25.0), self._gain((-left[0], -left[1]), 25.0))
            for pts, c in materials.car_finish(kind, color, length, width, body, glass, gains, rng):
                self.fill(img, self._local(o, pts), c)
            if kind == "Car":
                return
        if kind == "Car":
            self.fill(img, self._local(o, _rect(hl - 0.27 * length, -hl + 0.2 * length, hw - 0.1, -hw + 0.1)), glass)
            roof = np.clip(body * 1.06 + 6.0, 0, 255)
            self.fill(img, self._local(o, _rect(hl - 0.4 * length, -hl + 0.3 * length, hw - 0.26, -hw + 0.26)), roof)
        elif kind == "Van":
            self.fill(img, self._local(o, _rect(hl - 0.1 * length, hl - 0.2 * length, hw - 0.12, -hw + 0.12)), glass)
            roof = np.clip(body * 1.04 + 4.0, 0, 255)
            self.fill(img, self._local(o, _rect(hl - 0.24 * length, -hl + 0.05, hw - 0.15, -hw + 0.15)), roof)
            for k in range(1, 5):
                u = hl - 0.24 * length - k * (length * 0.7) / 5.0
                self.line(img, self._local(o, [(u, hw - 0.2), (u, -hw + 0.2)]), roof * 0.9, 0.08)
        else:  # truck: cab at the front, cargo box behind
            cab = np.clip(np.array(palette.PAINT_RGB[palette.pick(rng, palette.VAN_COLORS)], np.float32), 0, 255)
            self.fill(img, self._local(o, _rect(hl, hl - 0.22 * length, hw, -hw)), cab)
            self.fill(img, self._local(o, _rect(hl - 0.04, hl - 0.09 * length, hw - 0.15, -hw + 0.15)), glass)
            self.fill(img, self._local(o, _rect(hl - 0.25 * length, -hl, hw, -hw)), np.clip(body * 1.03, 0, 255))

    # --- buildings --------------------------------------------------------------------------

    def _lit(
        self, base: NDArray[np.float32], normal: tuple[float, float], pitch_deg: float | None = None
    ) -> NDArray[np.float32]:
        return light.lit(base, self._gain(normal, pitch_deg))

    def _gain(self, normal: tuple[float, float], pitch_deg: float | None = None) -> float:
        return light.facet_gain(self.sun, self.style, normal, pitch_deg)

    def _building(self, img: Canvas, o: SceneObject) -> None:
        rng = self.rng_for(o)
        roof_c = Color(str(o.attributes.get("roof_color", "gray")))
        if self.style.roof_tones:
            base = materials.roof_tone(roof_c, rng)
        else:
            base = np.array(palette.ROOF_RGB.get(roof_c, (120, 120, 120)), np.float32)
        base = np.clip(base * rng.uniform(0.93, 1.07, 3) * float(rng.uniform(0.9, 1.08)), 0, 255)
        shape = str(o.attributes.get("roof_shape", "flat"))
        painters = {"gable": self._gable, "hip": self._hip, "corrugated": self._corrugated}
        painters.get(shape, self._flat)(img, o, base, rng)

    def _axes(self, o: SceneObject) -> tuple[tuple[float, float], tuple[float, float]]:
        c, s = math.cos(o.yaw), math.sin(o.yaw)
        return (c, s), (-s, c)

    def _gable(self, img: Canvas, o: SceneObject, base: NDArray[np.float32], rng: np.random.Generator) -> None:
        length, width = self._dims(o)
        hl, hw = length / 2.0, width / 2.0
        _, left = self._axes(o)
        self.fill(img, self._local(o, [(hl, hw), (-hl, hw), (-hl, 0.0), (hl, 0.0)]), self._lit(base, left))
        self.fill(
            img, self._local(o, [(hl, 0.0), (-hl, 0.0), (-hl, -hw), (hl, -hw)]), self._lit(base, (-left[0], -left[1]))
        )
        self.line(img, self._local(o, [(hl, 0.0), (-hl, 0.0)]), base * 0.7, 0.25)
        self.line(img, o.polygon, base * 0.75, 0.2, closed=True)
        self._roof_details(img, o, base, rng, hl, hw)

    def _hip(self, img: Canvas, o: SceneObject, base: NDArray[np.float32], rng: np.random.Generator) -> None:
        length, width = self._dims(o)
        hl, hw = length / 2.0, width / 2.0
        front, left = self._axes(o)
        r = max(0.0, hl - hw)
        self.fill(img, self._local(o, [(hl, hw), (-hl, hw), (-r, 0.0), (r, 0.0)]), self._lit(base, left))
        self.fill(
            img, self._local(o, [(r, 0.0), (-r, 0.0), (-hl, -hw), (hl, -hw)]), self._lit(base, (-left[0], -left[1]))
        )
        self.fill(img, self._local(o, [(hl, hw), (r, 0.0), (hl, -hw)]), self._lit(base, front))
        self.fill(img, self._local(o, [(-hl, hw), (-r, 0.0), (-hl, -hw)]), self._lit(base, (-front[0], -front[1])))
        ridge = base * 0.72
        self.line(img, self._local(o, [(r, 0.0), (-r, 0.0)]), ridge, 0.2)
        for a, b in (((hl, hw), (r, 0.0)), ((hl, -hw), (r, 0.0)), ((-hl, hw), (-r, 0.0)), ((-hl, -hw), (-r, 0.0))):
            self.line(img, self._local(o, [a, b]), ridge, 0.15)
        self._roof_details(img, o, base, rng, hl, hw)

    def _roof_details(
        self, img: Canvas, o: SceneObject, base: NDArray[np.float32], rng: np.random.Generator, hl: float, hw: float
    ) -> None:
        if o.attributes.get("kind") != "house":
            return
        if rng.random() < 0.5:  # chimney on the ridge
            u = float(rng.uniform(-hl * 0.8, hl * 0.8))
            self.fill(img, self._local(o, _rect(u + 0.45, u - 0.45, 0.35, -0.35)), (120, 84, 70))
        if rng.random() < 0.14:  # solar panels on the sun-facing slope
            _, left = self._axes(o)
            to_sun = (-self.shadow_dir[0], -self.shadow_dir[1])
            sign = 1.0 if left[0] * to_sun[0] + left[1] * to_sun[1] > 0 else -1.0
            cols = max(1, int((hl * 1.4) // 1.1))
            for k in range(cols):
                u0 = -hl * 0.7 + k * 1.1
                v0, v1 = sign * 0.5, sign * (hw - 0.5)
                self.fill(img, self._local(o, _rect(u0 + 1.0, u0, v1, v0)), (34, 44, 78))
        if rng.random() < 0.2:  # a roof window
            u = float(rng.uniform(-hl * 0.6, hl * 0.6))
            self.fill(img, self._local(o, _rect(u + 0.4, u - 0.4, -hw * 0.3, -hw * 0.6)), (60, 66, 80))

    def _flat(self, img: Canvas, o: SceneObject, base: NDArray[np.float32], rng: np.random.Generator) -> None:
        length, width = self._dims(o)
        hl, hw = length / 2.0, width / 2.0
        self.fill(img, o.polygon, base)
        self.line(img, o.polygon, base * 0.72, 0.5, closed=True)
        if length * width < 30.0:
            return
        n_units = int(rng.integers(1, 2 + int(length * width / 120.0)))
        for _ in range(min(n_units, 12)):
            uw, vw = float(rng.uniform(0.8, 2.5)), float(rng.uniform(0.8, 2.0))
            u = float(rng.uniform(-hl + 1.0, max(-hl + 1.1, hl - 1.0 - uw)))
            v = float(rng.uniform(-hw + 1.0, max(-hw + 1.1, hw - 1.0 - vw)))
            self.fill(img, self._local(o, _rect(u + uw + 0.4, u + 0.4, v - 0.3, v - vw - 0.3)), base * 0.6)
            self.fill(img, self._local(o, _rect(u + uw, u, v, v - vw)), (178, 180, 182))
        if length * width > 400.0:  # roof lights in a grid
            for u in np.arange(-hl + 4.0, hl - 3.0, 6.0):
                for v in np.arange(-hw + 4.0, hw - 3.0, 7.0):
                    self.fill(img, self._local(o, _rect(u + 1.2, u, v + 0.8, v)), np.clip(base * 1.25 + 20.0, 0, 255))

    def _corrugated(self, img: Canvas, o: SceneObject, base: NDArray[np.float32], rng: np.random.Generator) -> None:
        length, width = self._dims(o)
        hl, hw = length / 2.0, width / 2.0
        self.fill(img, o.polygon, base)
        bay = float(rng.uniform(3.0, 4.5))
        n = max(1, int(length // bay))
        front, _ = self._axes(o)
        for k in range(n):
            u0 = -hl + k * length / n
            u1 = u0 + length / (2 * n)
            self.fill(img, self._local(o, _rect(u1, u0, hw, -hw)), self._lit(base, front, CORRUGATION_PITCH))
            back = self._lit(base, (-front[0], -front[1]), CORRUGATION_PITCH)
            self.fill(img, self._local(o, _rect(u1 + length / (2 * n), u1, hw, -hw)), back)
        self.line(img, o.polygon, base * 0.7, 0.4, closed=True)

    # --- trees -----------------------------------------------------------------------------

    def _tree(self, img: Canvas, o: SceneObject) -> None:
        rng = self.rng_for(o)
        center = o.style.get("center")
        cx, cy = (float(center[0]), float(center[1])) if isinstance(center, tuple) else o.position
        radius_v = o.style.get("radius", 3.0)
        radius = float(radius_v) if isinstance(radius_v, (int, float)) else 3.0
        base = np.array((50, 76, 38), np.float32) * rng.uniform(0.85, 1.2, 3).astype(np.float32)
        to_sun = (-self.shadow_dir[0], -self.shadow_dir[1])
        if self.style.canopy_scale == (1.0, 1.0):
            self.fill(img, o.polygon, base)
        else:  # a crown drawn larger than its footprint overhangs whatever is under it
            scale = float(rng.uniform(*self.style.canopy_scale))
            radius *= scale
            self.fill(img, [(cx + (x - cx) * scale, cy + (y - cy) * scale) for x, y in o.polygon], base)
            self.fill(
                img,
                _circle(cx - to_sun[0] * radius * 0.2, cy - to_sun[1] * radius * 0.2, radius * 0.8, 11),
                base * 0.74,
            )
        for _ in range(int(rng.integers(*self.style.canopy_blobs))):
            r = radius * float(rng.uniform(0.25, 0.5))
            a = float(rng.uniform(0, 2 * math.pi))
            d = radius * float(rng.uniform(0.0, 0.55))
            bx = cx + d * math.cos(a) + to_sun[0] * radius * 0.2
            by = cy + d * math.sin(a) + to_sun[1] * radius * 0.2
            light = np.clip(base * float(rng.uniform(1.1, 1.45)), 0, 255)
            self.fill(img, _circle(bx, by, r, 9), light)
        for _ in range(int(rng.integers(2, 5))):
            r = radius * float(rng.uniform(0.15, 0.3))
            a = float(rng.uniform(0, 2 * math.pi))
            d = radius * float(rng.uniform(0.3, 0.75))
            self.fill(img, _circle(cx + d * math.cos(a), cy + d * math.sin(a), r, 7), base * 0.7)

    # --- finish ----------------------------------------------------------------------------

    def _finish(self, img: Canvas, rng: np.random.Generator) -> NDArray[np.uint8]:
        return camera.develop(img, self.style, self.tint, rng, self.ppm)


def _style_list(o: SceneObject, key: str) -> list[Any]:
    v = o.style.get(key, [])
    return list(v) if isinstance(v, list) else []


def _rect(u0: float, u1: float, v0: float, v1: float) -> list[tuple[float, float]]:
    return [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]


def _circle(x: float, y: float, r: float, n: int) -> list[tuple[float, float]]:
    return [(x + r * math.cos(2 * math.pi * i / n), y + r * math.sin(2 * math.pi * i / n)) for i in range(n)]


def paint_scene(scene: Scene, ppm: float, seed: int, style: RenderStyle | None = None) -> NDArray[np.uint8]:
    """The RGB orthophoto (H×W×3 uint8, north up) of a scene at ``ppm`` pixels per metre."""
    return Painter(scene, ppm, seed, style or style_named(DEFAULT_STYLE)).paint()
