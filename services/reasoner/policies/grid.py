"""The SCM's explored layer as a grid, and coverage planning on it.

``ScmLayers.explored_b64`` is ``np.packbits`` of a row-major (height, width) bool grid whose row 0
is the north edge (cell (r, c) has its centre at x = x_min + (c + ½)·cell, y = y_max − (r + ½)·cell).
The planner marks the camera footprint as a square of half side ``a`` around each position (the
largest axis-aligned square inside the yawed footprint, so planned coverage is never optimistic).
"""

from __future__ import annotations

import base64
import binascii
import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from shared.errors import InvalidInput
from shared.geometry import Bounds
from shared.schemas.decision import ScmLayers

BoolGrid = NDArray[np.bool_]
#: The largest virtual grid a request's map bounds may ask for (a 20 km square at 5 m cells).
MAX_BLANK_CELLS = 16_000_000


def decode_explored(layers: ScmLayers) -> BoolGrid:
    """The explored grid (height, width), validated against the declared size."""
    try:
        raw = base64.b64decode(layers.explored_b64, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise InvalidInput("scm.explored_b64 is not valid base64") from exc
    n = layers.width * layers.height
    bits = np.unpackbits(np.frombuffer(raw, dtype=np.uint8))
    if bits.size < n or bits.size - n >= 8:
        raise InvalidInput(f"scm.explored_b64 holds {bits.size} bits, expected {n} (+ padding)")
    return bits[:n].reshape(layers.height, layers.width).astype(bool)


def encode_explored(grid: BoolGrid) -> str:
    return base64.b64encode(np.packbits(grid.astype(bool), axis=None).tobytes()).decode()


def footprint_half_side(altitude_m: float, yaw: float) -> float:
    """Half side of the largest axis-aligned square inside the yawed square footprint."""
    t = yaw % (math.pi / 2)
    return max(altitude_m, 1.0) / (abs(math.cos(t)) + abs(math.sin(t)))


@dataclass
class Grid:
    bounds: Bounds
    cell: float
    explored: BoolGrid

    @property
    def shape(self) -> tuple[int, int]:
        h, w = self.explored.shape
        return int(h), int(w)

    @classmethod
    def of(cls, layers: ScmLayers) -> Grid:
        return cls(layers.bounds.to_bounds(), layers.cell_m, decode_explored(layers))

    @classmethod
    def blank(cls, bounds: Bounds, cell: float) -> Grid:
        h = max(1, math.ceil(bounds.height / cell))
        w = max(1, math.ceil(bounds.width / cell))
        if h * w > MAX_BLANK_CELLS:  # the bounds come from the request: never allocate what they ask for
            raise InvalidInput(
                f"map_bounds of {bounds.width:.3g} x {bounds.height:.3g} m need {w} x {h} cells of {cell:g} m "
                f"(at most {MAX_BLANK_CELLS} cells)"
            )
        return cls(bounds, cell, np.zeros((h, w), dtype=bool))

    def centres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        h, w = self.shape
        xs = self.bounds.x_min + (np.arange(w, dtype=np.float64) + 0.5) * self.cell
        ys = self.bounds.y_max - (np.arange(h, dtype=np.float64) + 0.5) * self.cell
        return xs.astype(np.float64), ys.astype(np.float64)

    def mask(self, geom: BaseGeometry) -> BoolGrid:
        """Cells whose centre lies in ``geom``."""
        xs, ys = self.centres()
        gx, gy = np.meshgrid(xs, ys)
        out = np.zeros(self.shape, dtype=bool)
        minx, miny, maxx, maxy = geom.bounds
        sel = (gx >= minx) & (gx <= maxx) & (gy >= miny) & (gy <= maxy)
        if sel.any():
            out[sel] = shapely.contains_xy(geom, gx[sel], gy[sel]) | shapely.intersects_xy(
                geom.boundary, gx[sel], gy[sel]
            )
        return out

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        h, w = self.shape
        c = math.floor((x - self.bounds.x_min) / self.cell)
        r = math.floor((self.bounds.y_max - y) / self.cell)
        return min(max(r, 0), h - 1), min(max(c, 0), w - 1)

    def square(self, x: float, y: float, half: float) -> tuple[slice, slice]:
        """Row/column slices of the cells whose centres lie in the square of half side ``half``."""
        h, w = self.shape
        c0 = math.ceil((x - half - self.bounds.x_min) / self.cell - 0.5)
        c1 = math.floor((x + half - self.bounds.x_min) / self.cell - 0.5)
        r0 = math.ceil((self.bounds.y_max - (y + half)) / self.cell - 0.5)
        r1 = math.floor((self.bounds.y_max - (y - half)) / self.cell - 0.5)
        return slice(max(r0, 0), min(max(r1 + 1, 0), h)), slice(max(c0, 0), min(max(c1 + 1, 0), w))

    def mark(self, target: BoolGrid, x: float, y: float, half: float, value: bool = True) -> None:
        rs, cs = self.square(x, y, half)
        target[rs, cs] = value


def integral(mask: BoolGrid) -> NDArray[np.int64]:
    """Summed-area table with a zero first row and column."""
    h, w = mask.shape
    out = np.zeros((h + 1, w + 1), dtype=np.int64)
    out[1:, 1:] = np.cumsum(np.cumsum(mask.astype(np.int64), axis=0), axis=1)
    return out


def box_sums(
    table: NDArray[np.int64],
    rows0: NDArray[np.int64],
    rows1: NDArray[np.int64],
    cols0: NDArray[np.int64],
    cols1: NDArray[np.int64],
) -> NDArray[np.int64]:
    """Sums over [rows0, rows1) × [cols0, cols1) for many boxes at once."""
    return table[rows1, cols1] - table[rows0, cols1] - table[rows1, cols0] + table[rows0, cols0]
