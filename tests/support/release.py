"""A CityNav-release-layout world made from a generated one, as the release ships it.

The release has ``rgbd/<map>.png`` (RGB) and ``rgbd/<map>.tif`` (float64 absolute z, GeoTIFF tags)
and no ``rgbd/<map>.json``, no height PNG, no ``manifest.json`` and no ``citynav_map_metadata.json``;
its records carry only the reference keys. :func:`release_from` turns a directory written by
:func:`services.simulator.datasets.writer.write_dataset` into that layout (map renamed to
``birmingham_block_5`` by default), with the georeference in ModelPixelScale + ModelTiepoint (or a
ModelTransformation) and a nodata strip filled with −1 as the reference rasteriser does.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import tifffile

OBJECT_KEYS = ("map_name", "id", "name", "object_type", "position", "dimension", "descriptions", "contour")
TRAJECTORY_DROP = ("reference_length_m",)
NODATA_ROWS = 3


def geotiff_tags(
    x_min: float, y_max: float, mpp: float, *, transformation: bool = False, nodata: str | None = "-1"
) -> list[tuple[int, str, int, Any, bool]]:
    """tifffile ``extratags`` of a north-up GeoTIFF whose top-left corner is (x_min, y_max)."""
    tags: list[tuple[int, str, int, Any, bool]] = []
    if transformation:
        matrix = (mpp, 0.0, 0.0, x_min, 0.0, -mpp, 0.0, y_max, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        tags.append((34264, "d", 16, matrix, False))
    else:
        tags.append((33550, "d", 3, (mpp, mpp, 0.0), False))
        tags.append((33922, "d", 6, (0.0, 0.0, 0.0, x_min, y_max, 0.0), False))
    # GTModelType projected, GTRasterType PixelIsArea
    tags.append((34735, "H", 12, (1, 1, 0, 2, 1024, 0, 1, 1, 1025, 0, 1, 1), False))
    if nodata is not None:
        tags.append((42113, "s", 0, nodata, False))
    return tags


def release_from(world: Path, out: Path, *, map_name: str = "birmingham_block_5", transformation: bool = False) -> Path:
    """Copy ``world`` (one generated map) to ``out`` in the release layout; returns ``out``."""
    shutil.copytree(world, out)
    (out / "manifest.json").unlink()
    rgbd = out / "rgbd"
    georefs = sorted(rgbd.glob("*.json"))
    assert len(georefs) == 1, "one map per release fixture"
    g = json.loads(georefs[0].read_text())
    old = g["map_name"]
    area, block = map_name.rsplit("_block_", 1)
    b = g["bounds"]
    rgb = cv2.imread(str(rgbd / g["image"]), cv2.IMREAD_COLOR)
    above_cm = cv2.imread(str(rgbd / g["height"]["file"]), cv2.IMREAD_UNCHANGED)
    assert rgb is not None and above_cm is not None
    h, w = rgb.shape[:2]
    above = cv2.resize(above_cm, (w, h), interpolation=cv2.INTER_NEAREST).astype(np.float64) * g["height"]["scale_m"]
    z = g["ground_level"] + above
    z[:NODATA_ROWS, :] = -1.0  # the reference rasteriser's nodata fill
    tifffile.imwrite(
        rgbd / f"{map_name}.tif",
        z,
        extratags=geotiff_tags(b["x_min"], b["y_max"], 1.0 / g["ppm"], transformation=transformation),
    )
    (rgbd / g["image"]).rename(rgbd / f"{map_name}.png")
    (rgbd / g["height"]["file"]).unlink()
    georefs[0].unlink()

    objects_path = out / "cityrefer" / "objects.json"
    objects = json.loads(objects_path.read_text())
    objects_path.write_text(
        json.dumps(
            {
                map_name: {
                    k: {**{f: v[f] for f in OBJECT_KEYS if f in v}, "map_name": map_name}
                    for k, v in objects[old].items()
                }
            }
        )
    )
    pd_path = out / "cityrefer" / "processed_descriptions.json"
    pd = json.loads(pd_path.read_text())
    pd_path.write_text(
        json.dumps(
            {
                map_name: {
                    k: [{f: d[f] for f in ("target", "landmarks", "surroundings")} for d in descs]
                    for k, descs in pd[old].items()
                }
            }
        )
    )
    for path in sorted((out / "citynav").glob("*.json")):
        trajs = json.loads(path.read_text())
        for t in trajs:
            t["area"], t["block"] = area, block
            for key in TRAJECTORY_DROP:
                t.pop(key, None)
        path.write_text(json.dumps(trajs))
    return out


def set_tag(tif: Path, code: int, dtype: str, value: Any) -> None:
    """Rewrite ``tif`` with tag ``code`` replaced by ``value`` (or removed when ``value`` is None)."""
    with tifffile.TiffFile(tif) as t:
        data = t.asarray()
        tags: list[tuple[int, int | str, int, Any, bool]] = [
            (tag.code, int(tag.dtype), tag.count, tag.value, False)
            for tag in t.pages.first.tags
            if tag.code in (33550, 33922, 34264, 34735, 42113) and tag.code != code
        ]
    if value is not None:
        count = 0 if isinstance(value, str) else len(value)
        tags.append((code, dtype, count, value, False))
    tifffile.imwrite(tif, data, extratags=tags)
