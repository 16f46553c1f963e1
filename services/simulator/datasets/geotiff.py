"""GeoTIFF height rasters of a CityNav release: georeference from the tags, ground level from the cells.

The CityNav release ships ``rgbd/<map>.tif`` beside the orthophoto: the per-cell maximum z
(float64, metres, absolute) written by PDAL ``writers.gdal`` at 0.1 m, georeferenced by GeoTIFF
tags. The map bounds and scale come from

- ``ModelPixelScale`` (33550) + ``ModelTiepoint`` (33922): the usual north-up form, or
- ``ModelTransformation`` (34264): a 4×4 affine; only north-up, unrotated ones are accepted,

with ``GTRasterTypeGeoKey`` (1025 in ``GeoKeyDirectory``, 34735) = PixelIsPoint shifting the
origin by half a pixel. Only the tags are read for the georeference, not the cells.

The ground level, when no ``citynav_map_metadata.json`` gives one, is the
:data:`GROUND_PERCENTILE`-th percentile of the valid height cells (every
:data:`GROUND_STRIDE`-th row and column): the low end of the terrain, robust to a few stray low
cells. Cells equal to ``GDAL_NODATA`` (42113), non-finite ones and those equal to −1 (the
reference rasteriser fills nodata with −1, see geonav-citynav-facts §1) are not terrain.

Every problem is a :class:`~shared.errors.DatasetError` naming the file and the tag.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tifffile
from numpy.typing import NDArray

from services.simulator.datasets.files import rel
from shared.errors import DatasetError
from shared.geometry import Bounds

PIXEL_SCALE = "ModelPixelScale (33550)"
TIEPOINT = "ModelTiepoint (33922)"
TRANSFORMATION = "ModelTransformation (34264)"
GEOKEYS = "GeoKeyDirectory (34735)"
NODATA = "GDAL_NODATA (42113)"

#: Percentile of the valid height cells taken as the ground level when no metadata gives it.
GROUND_PERCENTILE = 2.0
#: Row/column stride of the cells the ground percentile is taken over (the raster is 0.1 m).
GROUND_STRIDE = 4
#: The reference rasteriser's nodata fill value (a boolean ``min() - 1`` bug).
REFERENCE_NODATA_FILL = -1.0

_RASTER_TYPE_KEY = 1025
_PIXEL_IS_POINT = 2
_LIBRARY_ERRORS = (ValueError, OSError, struct.error, IndexError, KeyError, TypeError, EOFError, MemoryError)


@dataclass(frozen=True, slots=True)
class GeoTiff:
    """What the tags of a GeoTIFF say: its size, where it lies and its nodata value."""

    file: str  # the name errors use (relative to the dataset root)
    width: int
    height: int
    bounds: Bounds
    mpp: float  # metres per pixel (square pixels)
    nodata: float | None

    @property
    def ppm(self) -> float:
        return 1.0 / self.mpp


def _numbers(tags: Any, code: int, field: str, file: str, lengths: str) -> tuple[float, ...] | None:
    """The finite numbers of tag ``code`` (None when absent); ``lengths`` e.g. "16", "2 or 3", "6n"."""
    tag = tags.get(code)
    if tag is None:
        return None
    value = tag.value
    if isinstance(value, int | float):  # tifffile gives a one-value tag as a scalar
        value = (value,)
    if not isinstance(value, tuple | list) or not all(isinstance(v, int | float) for v in value):
        raise DatasetError(file, f"expected numbers, got {str(value)[:60]!r}", field=field)
    nums = tuple(float(v) for v in value)
    if lengths.endswith("n"):
        step = int(lengths[:-1])
        fits = len(nums) >= step and len(nums) % step == 0
    else:
        fits = str(len(nums)) in lengths.split(" or ")
    if not fits:
        want = f"a multiple of {lengths[:-1]}" if lengths.endswith("n") else lengths
        raise DatasetError(file, f"has {len(nums)} values, expected {want}", field=field)
    if not all(math.isfinite(v) for v in nums):
        raise DatasetError(file, "has a non-finite value", field=field)
    return nums


def _pixel_is_point(tags: Any, file: str) -> bool:
    tag = tags.get(34735)
    if tag is None:
        return False
    keys = tag.value
    if not isinstance(keys, tuple | list) or len(keys) < 4 or not all(isinstance(k, int) for k in keys):
        raise DatasetError(file, "expected a list of unsigned shorts (4 + 4 per key)", field=GEOKEYS)
    n = keys[3]
    if len(keys) < 4 + 4 * n:
        raise DatasetError(file, f"declares {n} keys but holds {(len(keys) - 4) // 4}", field=GEOKEYS)
    for i in range(n):
        key, location, _, value = keys[4 + 4 * i : 8 + 4 * i]
        if key == _RASTER_TYPE_KEY and location == 0:
            return bool(value == _PIXEL_IS_POINT)
    return False


def _nodata(tags: Any, file: str) -> float | None:
    tag = tags.get(42113)
    if tag is None:
        return None
    text = str(tag.value).strip().strip("\x00")
    try:
        value = float(text)
    except ValueError:
        raise DatasetError(file, f"expected a number, got {text[:40]!r}", field=NODATA) from None
    return value if math.isfinite(value) else None


def _origin_and_scale(tags: Any, file: str) -> tuple[float, float, float, float]:
    """(x of the left edge, y of the top edge, metres per pixel in x, in y) from the tags."""
    matrix = _numbers(tags, 34264, TRANSFORMATION, file, "16")
    if matrix is not None:
        a, b, _, d, e, f, _, h = matrix[:8]
        if abs(b) > 1e-9 * abs(a) or abs(e) > 1e-9 * abs(f):
            raise DatasetError(file, "rotated or sheared rasters are not supported", field=TRANSFORMATION)
        if a <= 0 or f >= 0:
            raise DatasetError(
                file, f"needs x scale > 0 and y scale < 0 (north up), got {a:g}, {f:g}", field=TRANSFORMATION
            )
        return d, h, a, -f
    scale = _numbers(tags, 33550, PIXEL_SCALE, file, "2 or 3")
    tie = _numbers(tags, 33922, TIEPOINT, file, "6n")
    if scale is None or tie is None:
        missing = PIXEL_SCALE if scale is None else TIEPOINT
        raise DatasetError(
            file, f"no georeference: needs {PIXEL_SCALE} + {TIEPOINT}, or {TRANSFORMATION}", field=missing
        )
    sx, sy = scale[0], scale[1]
    if sx <= 0 or sy <= 0:
        raise DatasetError(file, f"needs positive x and y scales, got {sx:g}, {sy:g}", field=PIXEL_SCALE)
    i, j, _, x, y, _ = tie[:6]
    return x - i * sx, y + j * sy, sx, sy


def read_georeference(path: Path, root: Path) -> GeoTiff:
    """The georeference in the tags of ``path`` (the cells are not read)."""
    file = rel(root, path)
    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages.first
            tags = page.tags
            shape = tuple(int(s) for s in page.shape)
            x0, y0, sx, sy = _origin_and_scale(tags, file)
            point = _pixel_is_point(tags, file)
            nodata = _nodata(tags, file)
    except FileNotFoundError:
        raise DatasetError(file, "file is missing") from None
    except DatasetError:
        raise
    except _LIBRARY_ERRORS as exc:
        raise DatasetError(file, f"not a readable GeoTIFF file ({str(exc)[:80]})") from None
    if len(shape) < 2 or shape[0] < 1 or shape[1] < 1:
        raise DatasetError(file, f"not a 2-D raster (shape {shape})")
    if abs(sx - sy) > 1e-6 * max(sx, sy):
        raise DatasetError(file, f"pixels are not square ({sx:g} × {sy:g} m)", field=PIXEL_SCALE)
    if not 1e-3 <= sx <= 100.0:
        raise DatasetError(file, f"{sx:g} m per pixel is outside 0.001..100", field=PIXEL_SCALE)
    if point:  # the tiepoint names the centre of the pixel, not its corner
        x0, y0 = x0 - sx / 2.0, y0 + sy / 2.0
    h, w = shape[0], shape[1]
    return GeoTiff(file, w, h, Bounds(x0, y0 - h * sy, x0 + w * sx, y0), sx, nodata)


def read_height(path: Path, root: Path) -> NDArray[np.float64]:
    """The cells of a one-channel GeoTIFF as float64 (absolute z, metres)."""
    file = rel(root, path)
    try:
        data = tifffile.imread(path)
    except FileNotFoundError:
        raise DatasetError(file, "file is missing") from None
    except _LIBRARY_ERRORS as exc:
        raise DatasetError(file, f"not a readable GeoTIFF file ({str(exc)[:80]})") from None
    arr = np.asarray(data)
    if arr.ndim == 3 and arr.shape[-1] == 1:
        arr = arr[..., 0]
    if arr.ndim != 2:
        raise DatasetError(file, f"height raster must have one channel (shape {arr.shape})")
    if not np.issubdtype(arr.dtype, np.number):
        raise DatasetError(file, f"height raster must be numeric, got {arr.dtype}")
    return np.asarray(arr, dtype=np.float64)


def valid_cells(z: NDArray[np.float64], nodata: float | None) -> NDArray[np.bool_]:
    """Cells that hold terrain or objects: finite, not ``nodata``, not the reference fill −1."""
    ok = np.isfinite(z) & (z != REFERENCE_NODATA_FILL)
    if nodata is not None:
        ok &= z != nodata
    return np.asarray(ok, dtype=np.bool_)


def ground_from_height(z: NDArray[np.float64], geo: GeoTiff) -> float:
    """The :data:`GROUND_PERCENTILE`-th percentile of the valid cells (every :data:`GROUND_STRIDE`-th)."""
    sample = z[::GROUND_STRIDE, ::GROUND_STRIDE]
    cells = sample[valid_cells(sample, geo.nodata)]
    if cells.size == 0:
        raise DatasetError(geo.file, "height raster has no valid cell to take the ground level from")
    return float(np.percentile(cells, GROUND_PERCENTILE))
