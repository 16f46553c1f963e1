"""Large-region segmentation at reduced resolution: vegetation, pavement, buildings.

Rules are on perceptual quantities, not palette values: vegetation is green-hued and saturated;
trees are the darker, textured part of it (canopy and its self-shadow), grass the lighter, smoother
part; pavement is low-chroma mid-lightness; what is neither, in blobs of building size, is roof.
Pavement splits into parking lots (compact areas a wide opening keeps, once parked cars are closed
over) and roads (the long thin rest). Kernel sizes are metres turned into pixels through the
frame's ground sample distance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.arrays import u8
from services.perception.blobs import blob_from_mask
from services.perception.projection import Blob
from shared.schemas.vocab import ObjectClass

Mask = NDArray[np.uint8]


@dataclass(frozen=True)
class RegionParams:
    scale: int = 4  # regions are segmented at 1/scale resolution
    green_hue: tuple[int, int] = (28, 95)  # OpenCV hue (0..180)
    green_min_sat: int = 45
    paved_max_chroma: float = 16.0  # |a*|+|b*| in 8-bit Lab units
    paved_lightness: tuple[int, int] = (35, 185)  # 8-bit L
    tree_max_value: int = 95  # HSV value below which vegetation is canopy
    car_close_m: float = 5.5  # closing that fills parked cars inside pavement
    lot_open_m: float = 15.5  # opening wider than any road: what survives is a lot
    min_area_m2: dict[ObjectClass, float] = field(
        default_factory=lambda: {
            ObjectClass.BUILDING: 20.0,
            ObjectClass.PARKING_LOT: 300.0,
            ObjectClass.ROAD: 150.0,
            ObjectClass.GROUND: 150.0,
            ObjectClass.TREE_VEGETATION: 8.0,
        }
    )


@dataclass
class Regions:
    scale: int
    masks: dict[ObjectClass, Mask]  # at 1/scale, 0/255
    paved: Mask  # at 1/scale: road ∪ lot ∪ everything a vehicle may stand on
    blobs: list[Blob]
    vehicle_area: Mask  # at 1/scale: where a vehicle may be (not canopy, not roof)


def _kernel(metres: float, gsd_small: float) -> NDArray[np.uint8]:
    k = max(1, round(metres / gsd_small))
    k += (k + 1) % 2
    return u8(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))


def segment_regions(frame: NDArray[np.uint8], gsd: float, p: RegionParams) -> Regions:
    n = frame.shape[0]
    m = max(n // p.scale, 8)
    scale = n / m
    small = u8(cv2.resize(frame, (m, m), interpolation=cv2.INTER_AREA))
    g = gsd * scale
    hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV)
    lab = cv2.cvtColor(small, cv2.COLOR_RGB2Lab)
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    chroma = np.abs(lab[..., 1].astype(np.int16) - 128) + np.abs(lab[..., 2].astype(np.int16) - 128)
    green = (h >= p.green_hue[0]) & (h <= p.green_hue[1]) & (s >= p.green_min_sat)
    v_blur = cv2.blur(v, (3, 3))
    tree = green & (v_blur <= p.tree_max_value)
    grass = green & ~tree
    light = lab[..., 0]
    paved = (chroma <= p.paved_max_chroma) & (light >= p.paved_lightness[0]) & (light <= p.paved_lightness[1]) & ~green
    paved_u8 = paved.astype(np.uint8) * 255
    filled = u8(cv2.morphologyEx(paved_u8, cv2.MORPH_CLOSE, _kernel(p.car_close_m, g)))
    lot = u8(cv2.morphologyEx(filled, cv2.MORPH_OPEN, _kernel(p.lot_open_m, g)))
    road = u8(cv2.bitwise_and(filled, cv2.bitwise_not(lot)))
    building = (~green & ~paved).astype(np.uint8) * 255
    building = u8(cv2.bitwise_and(building, cv2.bitwise_not(filled)))
    building = u8(cv2.morphologyEx(building, cv2.MORPH_OPEN, _kernel(1.5, g)))
    masks = {
        ObjectClass.TREE_VEGETATION: u8(cv2.morphologyEx(tree.astype(np.uint8) * 255, cv2.MORPH_OPEN, _kernel(1.0, g))),
        ObjectClass.GROUND: u8(cv2.morphologyEx(grass.astype(np.uint8) * 255, cv2.MORPH_OPEN, _kernel(2.0, g))),
        ObjectClass.PARKING_LOT: lot,
        ObjectClass.ROAD: road,
        ObjectClass.BUILDING: building,
    }
    blobs: list[Blob] = []
    factor = round(scale)
    for cls, mask in masks.items():
        blobs += _components(mask, small, cls, g, factor, gsd, p.min_area_m2[cls])
    vehicle_area = np.full((m, m), 255, dtype=np.uint8)
    return Regions(factor, masks, filled, blobs, vehicle_area)


def _components(
    mask: Mask, small: NDArray[np.uint8], cls: ObjectClass, g: float, factor: int, gsd: float, min_area_m2: float
) -> list[Blob]:
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out: list[Blob] = []
    min_px = min_area_m2 / (g * g)
    for i in range(1, count):
        x, y, w, h, area = (int(v) for v in stats[i])
        if area < min_px:
            continue
        crop = (labels[y : y + h, x : x + w] == i).astype(np.uint8)
        blob = blob_from_mask(
            crop,
            small[y : y + h, x : x + w],
            cls,
            0.5,
            gsd=gsd,
            offset=(x, y),
            scale=factor,
            simplify_px=0.75,
        )
        if blob is not None:
            out.append(blob)
    return out
