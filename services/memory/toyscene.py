"""A synthetic scene for tests and benchmarks: named landmarks, parking rows of coloured cars, and
detections built the way perception builds them — ground-truth outlines projected into the nadir
frame with ``shared.geometry.world_to_image``, snapped to pixel centres (a mask's resolution), and
projected back with ``image_to_world``. Nothing here knows about memory's internals.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

import numpy as np

from shared.geometry import Point2D, Pose4D, footprint, image_to_world, world_to_image
from shared.schemas.detection import Detection, DetectionBatch
from shared.schemas.priors import BoundsModel, GeoPriors, Landmark
from shared.schemas.vocab import Color, LandmarkCategory, ObjectClass

CAR_LENGTH, CAR_WIDTH = 4.6, 1.8
VAN_LENGTH = 5.6
BAY_M = 2.7  # side-by-side spacing in a parking row
PALETTE = (Color.WHITE, Color.BLACK, Color.GRAY, Color.SILVER, Color.RED, Color.BLUE, Color.DARK_RED)


@dataclass(frozen=True)
class TruthObject:
    """A ground-truth object: an oriented rectangle."""

    key: str
    object_class: ObjectClass
    centre: tuple[float, float]
    length: float
    width: float
    heading: float  # long axis, radians
    color: Color

    def outline(self) -> list[tuple[float, float]]:
        return rectangle(self.centre, self.length, self.width, self.heading)


def rectangle(centre: tuple[float, float], length: float, width: float, heading: float) -> list[tuple[float, float]]:
    ux, uy = math.cos(heading), math.sin(heading)
    vx, vy = -uy, ux
    cx, cy = centre
    return [
        (cx + a * length / 2 * ux + b * width / 2 * vx, cy + a * length / 2 * uy + b * width / 2 * vy)
        for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))
    ]


def embedding_of(obj: TruthObject, rng: random.Random | None = None, noise: float = 0.0) -> list[float]:
    """A stand-in for perception's feature vector: class one-hot, colour one-hot, shape, noise."""
    v = np.zeros(len(ObjectClass) + len(Color) + 2)
    v[list(ObjectClass).index(obj.object_class)] = 1.0
    v[len(ObjectClass) + list(Color).index(obj.color)] = 1.0
    v[-2], v[-1] = obj.length / 10, obj.width / 10
    if rng is not None and noise > 0:
        v = v + np.array([rng.gauss(0, noise) for _ in range(len(v))])
    return [float(x) for x in v / np.linalg.norm(v)]


def detect(
    objects: list[TruthObject],
    pose: Pose4D,
    ground_level: float,
    image_size: int,
    *,
    rng: random.Random | None = None,
    score: float = 0.9,
    embedding_noise: float = 0.0,
    snap_pixels: bool = True,
) -> list[Detection]:
    """Detections of every object fully inside the frame, projected like perception does."""
    h = pose.z - ground_level
    out: list[Detection] = []
    for obj in objects:
        corners = np.array(obj.outline())
        rows, cols = world_to_image(corners[:, 0], corners[:, 1], pose, ground_level, image_size)
        rows, cols = np.asarray(rows), np.asarray(cols)
        if rows.min() < 0 or cols.min() < 0 or rows.max() > image_size - 1 or cols.max() > image_size - 1:
            continue
        if snap_pixels:
            rows, cols = np.round(rows), np.round(cols)
        xs, ys = image_to_world(rows, cols, pose, ground_level, image_size)
        cr, cc = world_to_image(obj.centre[0], obj.centre[1], pose, ground_level, image_size)
        cx, cy = image_to_world(float(cr), float(cc), pose, ground_level, image_size)
        poly = [Point2D(float(x), float(y)) for x, y in zip(np.asarray(xs), np.asarray(ys), strict=True)]
        g = 2 * h / image_size
        out.append(
            Detection(
                label=obj.object_class,
                phrase=obj.object_class.value.replace("_", " "),
                score=score,
                box_px=[float(cols.min()), float(rows.min()), float(cols.max()), float(rows.max())],
                world_polygon=poly,
                centroid=Point2D(float(cx), float(cy)),
                color=obj.color,
                color_confidence=0.8,
                embedding=embedding_of(obj, rng, embedding_noise),
                length_m=obj.length,
                width_m=obj.width,
                heading_rad=(obj.heading + math.pi / 2) % math.pi - math.pi / 2,
                area_m2=obj.length * obj.width if not snap_pixels else obj.length * obj.width - g,
            )
        )
    return out


def batch(
    episode_id: str,
    step: int,
    objects: list[TruthObject],
    pose: Pose4D,
    ground_level: float = 0.0,
    image_size: int = 512,
    *,
    rng: random.Random | None = None,
    embedding_noise: float = 0.0,
) -> DetectionBatch:
    """The DetectionBatch perception would publish for this pose."""
    dets = detect(objects, pose, ground_level, image_size, rng=rng, embedding_noise=embedding_noise)
    return DetectionBatch(
        episode_id=episode_id, step=step, pose=pose, ground_level=ground_level, image_size=image_size, detections=dets
    )


@dataclass
class ToyScene:
    priors: GeoPriors
    objects: list[TruthObject] = field(default_factory=list)

    def lot_rows(self) -> dict[str, list[list[TruthObject]]]:
        rows: dict[str, list[list[TruthObject]]] = {}
        for o in self.objects:
            lot, row, _ = o.key.split("/")
            rows.setdefault(lot, [])
            while len(rows[lot]) <= int(row):
                rows[lot].append([])
            rows[lot][int(row)].append(o)
        return rows


def parking_lot(
    name: str,
    origin: tuple[float, float],
    n_rows: int,
    per_row: int,
    rng: random.Random,
    *,
    row_pitch: float = 12.0,
    van_share: float = 0.0,
) -> tuple[Landmark, list[TruthObject]]:
    """A lot with ``n_rows`` east–west rows of north-facing cars, row 0 the northernmost."""
    x0, y0 = origin
    width = per_row * BAY_M + 6
    height = n_rows * row_pitch + 4
    poly = [(x0, y0), (x0 + width, y0), (x0 + width, y0 + height), (x0, y0 + height)]
    lm = Landmark(name=name, category=LandmarkCategory.PARKING_LOT, object_type="Parking", polygon=poly)
    cars = []
    for r in range(n_rows):
        cy = y0 + height - 2 - row_pitch / 2 - r * row_pitch
        for k in range(per_row):
            cx = x0 + 3 + BAY_M / 2 + k * BAY_M
            van = van_share > 0 and rng.random() < van_share
            cls, length = (ObjectClass.VAN_TRUCK, VAN_LENGTH) if van else (ObjectClass.CAR, CAR_LENGTH)
            colour = rng.choice(PALETTE)
            cars.append(TruthObject(f"{name}/{r}/{k}", cls, (cx, cy), length, CAR_WIDTH, math.pi / 2, colour))
    return lm, cars


def toy_city(
    seed: int = 0,
    *,
    size_m: float = 400.0,
    lots: int = 4,
    n_rows: int = 3,
    per_row: int = 10,
    van_share: float = 0.0,
) -> ToyScene:
    """Roads on a grid, a building and parking lots per cell, rows of cars in every lot."""
    rng = random.Random(seed)
    landmarks: list[Landmark] = []
    objects: list[TruthObject] = []
    cells = max(1, math.ceil(math.sqrt(lots)))
    pitch = size_m / cells
    street_names = ("Davey Road", "Celine Grove", "Bragg Road", "Walsall Road", "Merton Lane", "Hill Street")
    for i in range(cells + 1):
        y = min(i * pitch, size_m - 8)
        landmarks.append(
            Landmark(
                name=f"{street_names[i % len(street_names)]}" + (f" {i // len(street_names) + 1}" if i >= 6 else ""),
                category=LandmarkCategory.ROAD,
                object_type="TrafficRoad",
                polygon=[(0, y), (size_m, y), (size_m, y + 8), (0, y + 8)],
            )
        )
    made = 0
    for cy in range(cells):
        for cx in range(cells):
            if made >= lots:
                break
            ox, oy = cx * pitch + 12, cy * pitch + 14
            lot_w = per_row * BAY_M + 6
            lm, cars = parking_lot(f"Lot {letters(made)} Parking", (ox, oy), n_rows, per_row, rng, van_share=van_share)
            landmarks.append(lm)
            objects += cars
            bx = ox + lot_w + 10
            landmarks.append(
                Landmark(
                    name=f"Building {letters(made)} House",
                    category=LandmarkCategory.BUILDING,
                    object_type="Building",
                    polygon=[(bx, oy), (bx + 30, oy), (bx + 30, oy + 25), (bx, oy + 25)],
                )
            )
            made += 1
    priors = GeoPriors(
        map_name=f"toy_block_{seed}",
        bounds=BoundsModel(x_min=0, y_min=0, x_max=size_m, y_max=size_m),
        ground_level=0.0,
        landmarks=landmarks,
    )
    return ToyScene(priors, objects)


def letters(i: int) -> str:
    """0 → A, 25 → Z, 26 → AA, … (spreadsheet column names)."""
    out = ""
    i += 1
    while i:
        i, r = divmod(i - 1, 26)
        out = chr(65 + r) + out
    return out


def lawnmower(scene: ToyScene, altitude: float = 50.0, stride: float = 40.0) -> list[Pose4D]:
    """A coverage path over the block (north-up heading), for benchmarks and pictures."""
    b = scene.priors.bounds
    poses = []
    y = b.y_min + altitude
    flip = False
    while y <= b.y_max:
        xs = np.arange(b.x_min + altitude, b.x_max - altitude + 1e-6, stride)
        for x in xs[::-1] if flip else xs:
            poses.append(Pose4D(float(x), float(y), altitude + scene.priors.ground_level, math.pi / 2))
        flip = not flip
        y += stride
    return poses


def in_view(obj: TruthObject, pose: Pose4D, ground_level: float) -> bool:
    fp = footprint(pose, ground_level)
    xs, ys = [p.x for p in fp], [p.y for p in fp]
    return min(xs) <= obj.centre[0] <= max(xs) and min(ys) <= obj.centre[1] <= max(ys)
