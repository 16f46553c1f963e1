"""SCM rendering: a north-up PNG for the MLLM and for people (cv2 for shapes, Pillow for text).

Scale follows ARCHITECTURE §3 — ``col = (x − x_min)·s``, ``row = (y_max − y)·s`` with s pixels per
metre over the view: the whole block (padded to a square) or a square window of ``window`` metres
around the UAV. Layers, bottom to top: landmark areas and outlines, the explored area (translucent),
the trajectory, the view field, the observed objects in their class colours, the UAV with its
heading, then landmark names (placed so they do not overlap where avoidable), object ids, a legend,
a scale bar and a north arrow. The landmark layer and its labels are cached per view.
"""

from __future__ import annotations

import itertools
import math
import operator
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
import shapely
from numpy.typing import NDArray
from PIL import Image, ImageDraw

from services.memory.hsg.nodes import LandmarkNode, ObjectNode
from services.memory.scm import style
from services.memory.scm.labels import Box, LabelPlacer, ink_table
from services.memory.scm.state import CognitiveMap
from shared.geometry import Bounds
from shared.schemas.vocab import ObjectClass
from shared.settings.memory import ScmParams

Canvas = NDArray[np.uint8]
SHIFT = 4  # sub-pixel bits for cv2 drawing
NICE_LENGTHS = (1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 5000)
STATIC_CACHE = 8


@dataclass(frozen=True, slots=True)
class View:
    """The world square a canvas shows."""

    bounds: Bounds
    size: int

    @property
    def ppm(self) -> float:
        return self.size / self.bounds.width

    def to_px(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        s = self.ppm
        out = np.empty_like(xy, dtype=np.float64)
        out[..., 0] = (xy[..., 0] - self.bounds.x_min) * s
        out[..., 1] = (self.bounds.y_max - xy[..., 1]) * s
        return out

    def fixed(self, xy: NDArray[np.float64]) -> NDArray[np.int32]:
        return np.round(self.to_px(xy) * (1 << SHIFT)).astype(np.int32)


@dataclass(frozen=True, slots=True)
class Sprite:
    """A pre-rendered label and the anchors it may sit at (in priority order)."""

    pixels: Canvas
    anchors: list[tuple[float, float]]


@dataclass(frozen=True, slots=True)
class ObjectTable:
    """The object layer as columns, built in one pass (the drawing and the labels are vectorised)."""

    objects: Sequence[ObjectNode]
    counts: NDArray[np.int64]  # vertices per outline
    pts: NDArray[np.float64]  # every outline vertex, concatenated
    code: NDArray[np.int64]  # class code (palette index)
    xy: NDArray[np.float64]  # centroids
    last: NDArray[np.float64]
    conf: NDArray[np.float64]

    @classmethod
    def of(cls, objects: Sequence[ObjectNode]) -> ObjectTable:
        n = len(objects)
        if n == 0:
            empty = np.zeros(0)
            return cls(
                objects, np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros((0, 2)), empty, empty
            )
        outlines = list(map(_OUTLINE, objects))  # attrgetter + map: no bytecode per object
        xy = np.fromiter(itertools.chain.from_iterable(map(_CENTROID, objects)), np.float64, 2 * n).reshape(n, 2)
        return cls(
            objects,
            np.fromiter(map(len, outlines), np.int64, n),
            np.concatenate(outlines),
            np.fromiter(map(_CLASS_CODE.__getitem__, map(_CLASS, objects)), np.int64, n),
            xy,
            np.fromiter(map(_LAST, objects), np.float64, n),
            np.fromiter(map(_CONF, objects), np.float64, n),
        )


_OUTLINE = operator.attrgetter("outline")
_CENTROID = operator.attrgetter("centroid")
_CLASS = operator.attrgetter("object_class")
_LAST = operator.attrgetter("last")
_CONF = operator.attrgetter("conf")


def block_view(bounds: Bounds, size: int) -> View:
    side = max(bounds.width, bounds.height)
    cx, cy = (bounds.x_min + bounds.x_max) / 2, (bounds.y_min + bounds.y_max) / 2
    return View(Bounds(cx - side / 2, cy - side / 2, cx + side / 2, cy + side / 2), size)


def window_view(centre: tuple[float, float], window_m: float, size: int) -> View:
    h = window_m / 2
    return View(Bounds(centre[0] - h, centre[1] - h, centre[0] + h, centre[1] + h), size)


class ScmRenderer:
    def __init__(self, landmarks: Sequence[LandmarkNode], params: ScmParams | None = None) -> None:
        self.params = params or ScmParams()
        self.landmarks = list(landmarks)
        self._static: OrderedDict[View, tuple[Canvas, list[Sprite]]] = OrderedDict()

    # --- public ----------------------------------------------------------------------------

    def view_for(self, cmap: CognitiveMap, size: int, window_m: float | None) -> View:
        if window_m is None:
            return block_view(cmap.bounds, size)
        cur = cmap.current
        centre = (
            (cur.pose.x, cur.pose.y)
            if cur
            else ((cmap.bounds.x_min + cmap.bounds.x_max) / 2, (cmap.bounds.y_min + cmap.bounds.y_max) / 2)
        )
        return window_view(centre, window_m, size)

    def render(
        self, cmap: CognitiveMap, objects: Sequence[ObjectNode], size: int, window_m: float | None = None
    ) -> Canvas:
        """The SCM as an RGB array (size × size × 3)."""
        view = self.view_for(cmap, size, window_m)
        base, sprites = self._static_layer(cmap, view)
        img = base.copy()
        self._explored(img, cmap, view)
        self._trajectory(img, cmap, view)
        table = ObjectTable.of(objects)
        ink = self._objects(img, table, view)
        self._uav(img, cmap, view)
        placer = LabelPlacer(size, size, ink=ink_table(ink))
        placer.block(_reserved(size))
        self._landmark_labels(img, sprites, placer)
        self._object_ids(img, table, view, placer)
        self._legend(img, table, cmap, view)
        return img

    def png(self, cmap: CognitiveMap, objects: Sequence[ObjectNode], size: int, window_m: float | None = None) -> bytes:
        img = self.render(cmap, objects, size, window_m)
        params = [cv2.IMWRITE_PNG_COMPRESSION, self.params.png_compression]
        params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]  # row filters cost 3× the deflate
        ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), params)
        if not ok:  # pragma: no cover - cv2 only fails on invalid arrays
            raise RuntimeError("PNG encoding failed")
        return bytes(buf)

    # --- static: landmark areas, and their name sprites -----------------------------------

    def _static_layer(self, cmap: CognitiveMap, view: View) -> tuple[Canvas, list[Sprite]]:
        hit = self._static.get(view)
        if hit is not None:
            self._static.move_to_end(view)
            return hit
        size = view.size
        img = np.empty((size, size, 3), dtype=np.uint8)
        img[:] = style.OUTSIDE
        block = np.array(
            [
                (cmap.bounds.x_min, cmap.bounds.y_min),
                (cmap.bounds.x_max, cmap.bounds.y_min),
                (cmap.bounds.x_max, cmap.bounds.y_max),
                (cmap.bounds.x_min, cmap.bounds.y_max),
            ]
        )
        cv2.fillPoly(img, [view.fixed(block)], style.BACKGROUND, lineType=cv2.LINE_AA, shift=SHIFT)
        visible = [lm for lm in self.landmarks if _intersects(lm.bbox, view.bounds)]
        rank = {c: i for i, c in enumerate(style.LANDMARK_ORDER)}
        for lm in sorted(visible, key=lambda m: (rank[m.category], -m.area, m.seq)):
            fill, edge = style.LANDMARK_COLOURS[lm.category]
            pts = view.fixed(lm.outline)
            cv2.fillPoly(img, [pts], fill, lineType=cv2.LINE_AA, shift=SHIFT)
            cv2.polylines(img, [pts], True, edge, 2, lineType=cv2.LINE_AA, shift=SHIFT)
        sprites = [self._sprite(lm, view) for lm in sorted(visible, key=lambda m: (-m.area, m.seq))]
        self._static[view] = (img, sprites)
        while len(self._static) > STATIC_CACHE:
            self._static.popitem(last=False)
        return img, sprites

    def _sprite(self, lm: LandmarkNode, view: View) -> Sprite:
        """The name label of a landmark, rendered once, with its candidate anchors."""
        fnt = style.font(max(10, round(view.size / 66)))
        text = lm.landmark_name if len(lm.landmark_name) <= 40 else lm.landmark_name[:39] + "…"
        x0, y0, x1, y1 = fnt.getbbox(text)
        w, h = int(x1 - x0) + 8, int(y1 - y0) + 6
        pil = Image.new("RGB", (w, h), style.LABEL_BOX)
        draw = ImageDraw.Draw(pil)
        draw.rectangle((0, 0, w - 1, h - 1), outline=style.LABEL_EDGE)
        draw.text((4 - x0, 3 - y0), text, font=fnt, fill=style.TEXT)
        inner = shapely.clip_by_rect(lm.geom, *view.bounds)
        rp = shapely.point_on_surface(inner if not inner.is_empty else lm.geom)
        (ax, ay) = view.to_px(np.array([[rp.x, rp.y]]))[0]
        bx0, by0, bx1, by1 = lm.bbox
        (cx, top), (_, bottom) = view.to_px(np.array([[(bx0 + bx1) / 2, by1], [(bx0 + bx1) / 2, by0]]))
        inside = (float(ax), float(ay))
        outside = [(float(cx), float(top) - h / 2 - 3), (float(cx), float(bottom) + h / 2 + 3)]
        fits = w <= 0.8 * (bx1 - bx0) * view.ppm and h <= 0.8 * (by1 - by0) * view.ppm
        # a name that fits goes inside its outline; one wider than it sits above (or below) it
        return Sprite(np.asarray(pil), [inside, *outside] if fits else [*outside, inside])

    def _landmark_labels(self, img: Canvas, sprites: list[Sprite], placer: LabelPlacer) -> None:
        for sp in sprites:
            h, w = sp.pixels.shape[:2]
            box = placer.place(sp.anchors, w, h, accept_ink=0.05)
            if box is None:  # pragma: no cover - required placements always return a box
                continue
            _paste(img, sp.pixels, round(box[0]), round(box[1]))

    # --- dynamic layers --------------------------------------------------------------------

    def _explored(self, img: Canvas, cmap: CognitiveMap, view: View) -> None:
        if not cmap.poses:
            return
        # raster pixel (c, r) has its centre at world (x_min + (c+½)·cell, y_max − (r+½)·cell)
        k = cmap.cell_m * view.ppm
        tx = (cmap.bounds.x_min - view.bounds.x_min) * view.ppm + 0.5 * k - 0.5
        ty = (view.bounds.y_max - cmap.bounds.y_max) * view.ppm + 0.5 * k - 0.5
        m = np.array([[k, 0.0, tx], [0.0, k, ty]])
        mask = cv2.warpAffine(cmap.explored, m, (view.size, view.size), flags=cv2.INTER_NEAREST)
        tint = _flat(img.shape, style.EXPLORED)
        a = style.EXPLORED_ALPHA
        blended = cv2.addWeighted(img, 1 - a, tint, a, 0.0)
        cv2.copyTo(blended, mask, img)

    def _trajectory(self, img: Canvas, cmap: CognitiveMap, view: View) -> None:
        if not cmap.poses:
            return
        fp = np.array([(p.x, p.y) for p in cmap.view_field()])
        cv2.polylines(img, [view.fixed(fp)], True, style.VIEW_FIELD, 2, lineType=cv2.LINE_AA, shift=SHIFT)
        pts = view.fixed(np.array([(r.pose.x, r.pose.y) for r in cmap.poses]))
        if len(pts) > 1:
            cv2.polylines(img, [pts], False, style.TRAJECTORY, 1, lineType=cv2.LINE_AA, shift=SHIFT)
        r = max(2, view.size // 400) << SHIFT
        for p in pts[:: max(1, len(pts) // 200)]:
            cv2.circle(img, (int(p[0]), int(p[1])), r, style.TRAJECTORY, -1, lineType=cv2.LINE_AA, shift=SHIFT)

    def _objects(self, img: Canvas, table: ObjectTable, view: View) -> NDArray[np.uint8]:
        """Draw the objects; returns their ink mask (for label placement).

        All outlines go through one vectorised transform into a class-index mask (one fillPoly per
        class and vertex count), which is coloured through a palette; outlines are added
        (anti-aliased) when few enough objects are visible for them to be seen.
        """
        mask = np.zeros(img.shape[:2], dtype=np.uint8)
        if not len(table.counts):
            return mask
        counts, pts, code = table.counts, table.pts, table.code
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        lo_x, hi_x = np.minimum.reduceat(pts[:, 0], starts), np.maximum.reduceat(pts[:, 0], starts)
        lo_y, hi_y = np.minimum.reduceat(pts[:, 1], starts), np.maximum.reduceat(pts[:, 1], starts)
        b = view.bounds
        visible = (hi_x >= b.x_min) & (lo_x <= b.x_max) & (hi_y >= b.y_min) & (lo_y <= b.y_max)
        fixed = view.fixed(pts)
        groups: list[NDArray[np.int32] | list[NDArray[np.int32]]] = []
        for c in np.unique(code[visible]).tolist():
            sel = visible & (code == c)
            for k in np.unique(counts[sel]).tolist():
                idx = np.flatnonzero(sel & (counts == k))
                # polygons of k vertices as one (n, k, 2) array: one fillPoly, no per-object split
                rows = (starts[idx][:, None] + np.arange(k)[None, :]).ravel()
                polys = fixed[rows].reshape(len(idx), k, 2)
                cv2.fillPoly(mask, polys, c, lineType=cv2.LINE_8, shift=SHIFT)
                groups.append(polys)
        colours = cv2.LUT(cv2.cvtColor(mask, cv2.COLOR_GRAY2RGB), _PALETTE)
        cv2.copyTo(colours, mask, img)
        if int(visible.sum()) <= self.params.outline_limit:
            for polys in groups:
                cv2.polylines(img, list(polys), True, (30, 30, 30), 1, lineType=cv2.LINE_AA, shift=SHIFT)
        return mask

    def _uav(self, img: Canvas, cmap: CognitiveMap, view: View) -> None:
        cur = cmap.current
        if cur is None:
            return
        (px, py) = view.to_px(np.array([[cur.pose.x, cur.pose.y]]))[0]
        length = max(10.0, view.size / 60)
        fx, fy = math.cos(cur.pose.yaw), -math.sin(cur.pose.yaw)  # canvas rows grow southwards
        lx, ly = -fy, fx
        tri = np.array(
            [
                (px + fx * length, py + fy * length),
                (px - fx * length * 0.5 + lx * length * 0.6, py - fy * length * 0.5 + ly * length * 0.6),
                (px - fx * length * 0.5 - lx * length * 0.6, py - fy * length * 0.5 - ly * length * 0.6),
            ]
        )
        pts = np.round(tri * (1 << SHIFT)).astype(np.int32)
        cv2.fillPoly(img, [pts], style.UAV_FILL, lineType=cv2.LINE_AA, shift=SHIFT)
        cv2.polylines(img, [pts], True, style.UAV_EDGE, 2, lineType=cv2.LINE_AA, shift=SHIFT)

    def _object_ids(self, img: Canvas, table: ObjectTable, view: View, placer: LabelPlacer) -> None:
        limit = self.params.max_object_labels
        if limit == 0 or not len(table.counts):
            return
        scale = max(0.35, view.size / 1024 * 0.42)
        (tw, th), base = cv2.getTextSize("car_0000", cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        char_w = tw / 8
        b = view.bounds
        cx, cy, last, conf = table.xy[:, 0], table.xy[:, 1], table.last, table.conf
        visible = np.flatnonzero((cx >= b.x_min) & (cx <= b.x_max) & (cy >= b.y_min) & (cy <= b.y_max))
        # most recently seen first, then the most confident, then creation (= list) order
        order = visible[np.lexsort((visible, -conf[visible], -last[visible]))][:limit]
        chosen = [table.objects[i] for i in order.tolist()]
        anchors = view.to_px(table.xy[order])
        for o, (ax, ay) in zip(chosen, anchors.tolist(), strict=True):
            w, h = char_w * len(o.id) + 4, th + base + 2
            box = placer.place([(float(ax), float(ay) - h)], w, h, required=False, tries=5, max_ink=0.1)
            if box is None:
                continue
            x0, y0 = int(box[0]), int(box[1])
            bx, by = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
            if math.hypot(bx - ax, by - ay) > 1.5 * h:  # displaced: a leader line to the object
                ex = min(max(ax, box[0]), box[2])
                ey = min(max(ay, box[1]), box[3])
                cv2.line(img, (round(ex), round(ey)), (round(ax), round(ay)), style.LABEL_EDGE, 1, cv2.LINE_AA)
            cv2.rectangle(img, (x0, y0), (int(box[2]), int(box[3])), style.LABEL_BOX, -1)
            cv2.putText(img, o.id, (x0 + 2, y0 + th + 1), cv2.FONT_HERSHEY_SIMPLEX, scale, style.TEXT, 1, cv2.LINE_AA)

    def _legend(self, img: Canvas, table: ObjectTable, cmap: CognitiveMap, view: View) -> None:
        size = view.size
        scale = max(0.35, size / 1024 * 0.45)
        (_, th), base = cv2.getTextSize("Xg", cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        line = th + base + 4
        present = set(np.unique(table.code).tolist())
        classes = [c for c in ObjectClass if _CLASS_CODE[c] in present]
        rows: list[tuple[str, tuple[int, int, int], str]] = [
            (c.value.replace("_", " "), style.CLASS_COLOURS[c], "box") for c in classes
        ]
        rows += [("explored", style.EXPLORED, "box"), ("view field", style.VIEW_FIELD, "frame")]
        rows += [("trajectory", style.TRAJECTORY, "line"), ("UAV heading", style.UAV_FILL, "box")]
        x0, y0 = 8, 8
        width = int(size * 0.16)
        height = line * len(rows) + 8
        sub = img[y0 : y0 + height, x0 : x0 + width]
        sub[:] = (sub.astype(np.float32) * 0.25 + 255 * 0.75).astype(np.uint8)
        cv2.rectangle(img, (x0, y0), (x0 + width, y0 + height), style.LABEL_EDGE, 1)
        sw = th + 2
        for i, (text, colour, kind) in enumerate(rows):
            y = y0 + 4 + i * line
            if kind == "box":
                cv2.rectangle(img, (x0 + 6, y + 1), (x0 + 6 + sw, y + 1 + sw), colour, -1)
            elif kind == "frame":
                cv2.rectangle(img, (x0 + 6, y + 1), (x0 + 6 + sw, y + 1 + sw), colour, 2)
            else:
                cv2.line(img, (x0 + 6, y + 1 + sw // 2), (x0 + 6 + sw, y + 1 + sw // 2), colour, 2)
            cv2.putText(
                img, text, (x0 + 12 + sw, y + th + 1), cv2.FONT_HERSHEY_SIMPLEX, scale, style.TEXT, 1, cv2.LINE_AA
            )
        self._scale_bar(img, view, scale)
        self._north(img, view, scale)
        if cmap.current is not None:
            text = f"step {cmap.current.step}  {cmap.priors.map_name}"
            (tw, _), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
            cv2.putText(
                img, text, (size - tw - 8, size - 10), cv2.FONT_HERSHEY_SIMPLEX, scale, style.TEXT, 1, cv2.LINE_AA
            )

    def _scale_bar(self, img: Canvas, view: View, scale: float) -> None:
        target = view.bounds.width * 0.2
        metres = min(NICE_LENGTHS, key=lambda n: abs(n - target))
        px = metres * view.ppm
        x0, y = 12, view.size - 16
        x1 = int(x0 + px)
        cv2.rectangle(img, (x0 - 4, y - 24), (x1 + 50, y + 6), (255, 255, 255), -1)
        cv2.line(img, (x0, y), (x1, y), style.TEXT, 3)
        for x in (x0, (x0 + x1) // 2, x1):
            cv2.line(img, (x, y - 6), (x, y + 3), style.TEXT, 2)
        cv2.putText(img, f"{metres} m", (x1 + 6, y + 2), cv2.FONT_HERSHEY_SIMPLEX, scale, style.TEXT, 1, cv2.LINE_AA)

    def _north(self, img: Canvas, view: View, scale: float) -> None:
        s = view.size
        cx, top = s - 26, 12
        tri = np.array([(cx, top), (cx - 9, top + 24), (cx + 9, top + 24)], dtype=np.int32)
        cv2.fillPoly(img, [tri], style.TEXT, lineType=cv2.LINE_AA)
        cv2.putText(img, "N", (cx - 7, top + 44), cv2.FONT_HERSHEY_SIMPLEX, scale * 1.3, style.TEXT, 2, cv2.LINE_AA)


_CLASS_CODE: dict[ObjectClass, int] = {c: i + 1 for i, c in enumerate(ObjectClass)}
_PALETTE = np.zeros((256, 1, 3), dtype=np.uint8)
for _cls, _code in _CLASS_CODE.items():
    _PALETTE[_code, 0] = style.CLASS_COLOURS[_cls]


@lru_cache(maxsize=4)
def _flat(shape: tuple[int, ...], colour: style.RGB) -> Canvas:
    out = np.empty(shape, dtype=np.uint8)
    out[:] = colour
    out.setflags(write=False)
    return out


def _paste(img: Canvas, sprite: Canvas, x: int, y: int) -> None:
    h, w = sprite.shape[:2]
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, img.shape[1]), min(y + h, img.shape[0])
    if x1 > x0 and y1 > y0:
        img[y0:y1, x0:x1] = sprite[y0 - y : y1 - y, x0 - x : x1 - x]


def _intersects(bbox: list[float], b: Bounds) -> bool:
    return not (bbox[2] < b.x_min or bbox[0] > b.x_max or bbox[3] < b.y_min or bbox[1] > b.y_max)


def _reserved(size: int) -> list[Box]:
    """Legend (top left), north arrow (top right) and scale bar (bottom left)."""
    return [
        (0.0, 0.0, size * 0.16 + 16, size * 0.2 + 16),
        (size - 50.0, 0.0, float(size), 64.0),
        (0.0, size - 44.0, size * 0.3, float(size)),
    ]
