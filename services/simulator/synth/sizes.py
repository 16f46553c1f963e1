"""Object size distributions: the CityRefer box sizes shipped with the repository, or built-in ones.

``data/cityrefer_bbox_size.csv`` (CityRefer metadata, MIT, notice in ``data/LICENSE-CityRefer.txt``)
lists axis-aligned box sizes of real SensatUrban objects with their label (2 building, 5 parking,
9 car). It ships inside the package and is the default, so the same seed gives the same bytes on
every checkout: nothing outside the repository (``GEONAV_REALDATA_DIR``, ``../shared``) is read.
``--sizes FILE`` still overrides it and ``--builtin-sizes`` selects distributions fitted to the same
percentiles; the manifest of a generated world records which source (and its SHA-256) was used.
"""

from __future__ import annotations

import csv
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from shared.errors import DatasetError

LABEL_BUILDING = 2
LABEL_PARKING = 5
LABEL_CAR = 9

#: Built-in (long side, short side, height) percentiles 5/25/50/75/95 of the CityRefer boxes.
_BUILTIN: dict[int, tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = {
    LABEL_BUILDING: ((6.8, 9.9, 15.1, 26.7, 58.0), (4.4, 7.2, 10.4, 18.6, 39.7), (4.0, 8.2, 10.0, 13.7, 20.7)),
    LABEL_PARKING: ((9.4, 18.7, 33.3, 55.4, 92.4), (5.9, 11.2, 21.0, 38.1, 65.8), (0.3, 0.5, 0.8, 1.3, 2.0)),
    LABEL_CAR: ((3.8, 4.3, 4.6, 5.1, 15.3), (2.2, 2.8, 3.2, 3.9, 8.2), (1.1, 1.3, 1.4, 1.6, 2.2)),
}


#: The CityRefer size table shipped with the package (the default source).
SHIPPED_SIZES = Path(__file__).resolve().parent / "data" / "cityrefer_bbox_size.csv"


def default_sizes_path() -> Path:
    """The shipped CityRefer ``bbox_size.csv``; the environment never changes it."""
    return SHIPPED_SIZES


@dataclass(frozen=True)
class SizeTable:
    """Per-label arrays of (long, short, height) box sizes to sample from."""

    boxes: dict[int, NDArray[np.float64]]
    source: str  # "builtin" or "<file name> sha256:<hex>"

    def sample(
        self, rng: np.random.Generator, label: int, long_range: tuple[float, float]
    ) -> tuple[float, float, float]:
        """A (long, short, height) triple of ``label`` whose long side lies in ``long_range``."""
        arr = self.boxes[label]
        sel = arr[(arr[:, 0] >= long_range[0]) & (arr[:, 0] <= long_range[1])]
        if len(sel) == 0:
            sel = arr
        row = sel[int(rng.integers(len(sel)))]
        jitter = rng.uniform(0.95, 1.05, size=3)
        lo, hi = long_range
        long_side = float(np.clip(row[0] * jitter[0], lo, hi))
        return long_side, float(row[1] * jitter[1]), float(row[2] * jitter[2])


def _builtin_boxes() -> dict[int, NDArray[np.float64]]:
    """Piecewise-linear quantile samples reproducing the CityRefer percentiles (deterministic)."""
    q = np.linspace(0.0, 1.0, 201)
    knots = np.array([0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0])
    out: dict[int, NDArray[np.float64]] = {}
    for label, cols in _BUILTIN.items():
        columns = []
        for pct in cols:
            vals = np.array([pct[0] * 0.8, *pct, pct[-1] * 1.2])
            columns.append(np.interp(q, knots, vals))
        out[label] = np.stack(columns, axis=1)
    return out


def load_sizes(path: Path | None) -> SizeTable:
    """Sizes from ``bbox_size.csv`` (columns index, x_len, y_len, z_len, label_id) or built-in ones."""
    if path is None:
        return SizeTable(_builtin_boxes(), "builtin")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DatasetError(str(path), f"cannot read: {exc.strerror}") from None
    rows: dict[int, list[tuple[float, float, float]]] = {LABEL_BUILDING: [], LABEL_PARKING: [], LABEL_CAR: []}
    reader = csv.DictReader(data.decode("utf-8", errors="replace").splitlines())
    for i, rec in enumerate(reader):
        try:
            x, y, z = float(rec["x_len"]), float(rec["y_len"]), float(rec["z_len"])
            label = int(float(rec["label_id"]))
        except (KeyError, TypeError, ValueError):
            raise DatasetError(str(path), "expected numeric x_len, y_len, z_len, label_id", record=str(i)) from None
        if label in rows and x > 0 and y > 0:
            rows[label].append((max(x, y), min(x, y), z))
    boxes = _builtin_boxes()
    for label, vals in rows.items():
        if len(vals) >= 20:
            boxes[label] = np.asarray(vals, dtype=np.float64)
    digest = hashlib.sha256(data).hexdigest()
    return SizeTable(boxes, f"{path.name} sha256:{digest}")
