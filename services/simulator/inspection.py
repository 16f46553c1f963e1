"""Tools for people: a map picture with landmark outlines and names, and dataset verification.

``verify`` loads the whole dataset (every file and field is validated, every orthophoto decoded),
re-checks synthetic descriptions against the ground truth, and compares SHA-256 digests with
``citynav_official_inputs_inventory.json`` for the files it lists (the inventory names them
``data/cityrefer/...`` and ``data/processed_citynav/...``; they are looked up under the dataset
root as ``cityrefer/...`` and ``citynav/...``).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from services.simulator.datasets.citynav import CityNavDataset
from services.simulator.datasets.files import read_json
from services.simulator.world import World
from shared.errors import DatasetError, GeoNavError
from shared.geometry import world_to_pixel_array
from shared.schemas.vocab import LandmarkCategory

CATEGORY_BGR = {
    LandmarkCategory.ROAD: (60, 60, 230),
    LandmarkCategory.BUILDING: (0, 200, 255),
    LandmarkCategory.POI: (255, 0, 255),
    LandmarkCategory.PARKING_LOT: (255, 200, 0),
    LandmarkCategory.GREEN_SPACE: (0, 230, 0),
    LandmarkCategory.OTHER: (255, 255, 255),
}
INVENTORY_NAME = "citynav_official_inputs_inventory.json"


def default_inventory() -> Path | None:
    env = os.environ.get("GEONAV_REALDATA_DIR")
    roots = [Path(env)] if env else []
    roots.append(Path(__file__).resolve().parents[2].parent / "shared" / "realdata")
    for root in roots:
        if (root / INVENTORY_NAME).is_file():
            return root / INVENTORY_NAME
    return None


def map_picture(world: World, max_size: int = 2000) -> NDArray[np.uint8]:
    """The orthophoto (BGR) with every landmark outlined in its category colour and named."""
    raster = world.raster()
    scale = min(1.0, max_size / max(raster.shape[:2]))
    img = cv2.cvtColor(raster, cv2.COLOR_RGB2BGR)
    if scale < 1.0:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    ppm = world.ppm * scale
    labels = []
    for lm in world.landmarks:
        pts = world_to_pixel_array(np.asarray(lm.polygon, dtype=np.float64), world.bounds, ppm)
        color = CATEGORY_BGR.get(lm.category, (255, 255, 255))
        thick = 1 if lm.category is LandmarkCategory.ROAD else 2
        cv2.polylines(img, [np.round(pts * 8).astype(np.int32)], True, color, thick, cv2.LINE_AA, 3)
        anchor = lm.center
        if lm.category is LandmarkCategory.ROAD:  # off the middle, so crossing roads' names do not collide
            xs, ys = [p.x for p in lm.polygon], [p.y for p in lm.polygon]
            long_x = max(xs) - min(xs) >= max(ys) - min(ys)
            anchor = type(anchor)(
                min(xs) + 0.12 * (max(xs) - min(xs)) if long_x else anchor.x,
                anchor.y if long_x else min(ys) + 0.62 * (max(ys) - min(ys)),
            )
        c = world_to_pixel_array(np.asarray([anchor], dtype=np.float64), world.bounds, ppm)[0]
        labels.append((lm.name, int(c[0]), int(c[1]), color))
    font, fs = cv2.FONT_HERSHEY_SIMPLEX, max(0.35, 0.45 * img.shape[1] / 1000)
    for name, x, y, color in labels:
        (tw, th), base = cv2.getTextSize(name, font, fs, 1)
        x0 = int(np.clip(x - tw // 2, 2, img.shape[1] - tw - 2))
        y0 = int(np.clip(y, th + 4, img.shape[0] - 4))
        cv2.rectangle(img, (x0 - 2, y0 - th - 3), (x0 + tw + 2, y0 + base), (255, 255, 255), -1)
        cv2.rectangle(img, (x0 - 2, y0 - th - 3), (x0 + tw + 2, y0 + base), color, 1)
        cv2.putText(img, name, (x0, y0), font, fs, (20, 20, 20), 1, cv2.LINE_AA)
    return np.asarray(img, dtype=np.uint8)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _candidates(inventory_path: str) -> list[str]:
    p = inventory_path.removeprefix("data/")
    out = [p]
    if p.startswith("processed_citynav/"):
        out.append("citynav/" + p.removeprefix("processed_citynav/"))
    return out


def checksums(root: Path, inventory: Path, *, compare: bool = True) -> list[dict[str, Any]]:
    """One row per inventory entry: ``ok``, ``mismatch`` or ``skipped`` (not in the dataset)."""
    data = read_json(inventory)
    entries = data.get("input_sha256") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        raise DatasetError(str(inventory), "expected an 'input_sha256' list")
    rows = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or not {"path", "sha256"} <= entry.keys():
            raise DatasetError(str(inventory), "entry needs path and sha256", record=str(i))
        found = next((root / c for c in _candidates(str(entry["path"])) if (root / c).is_file()), None)
        if found is None or not compare:
            rows.append({"file": entry["path"], "status": "skipped", "why": "not in this dataset"})
            continue
        digest = _sha256(found)
        ok = digest == entry["sha256"]
        rows.append(
            {
                "file": str(found.relative_to(root)),
                "status": "ok" if ok else "mismatch",
                "sha256": digest,
                "expected": entry["sha256"],
            }
        )
    return rows


def verify(root: Path, inventory: Path | None) -> dict[str, Any]:
    """Load and check a dataset; the report says what was checked, skipped and wrong."""
    from services.simulator.synth.checker import GroundTruth, parse_constraints, singles_out

    report: dict[str, Any] = {"root": str(root), "ok": True, "problems": []}
    try:
        ds = CityNavDataset(root)
        for w in ds.worlds():
            w.raster()
    except GeoNavError as exc:
        report["ok"] = False
        report["problems"].append(exc.message)
        return report
    episodes = ds.episodes()
    report["maps"] = len(ds.map_names())
    report["episodes"] = len(episodes)
    checked = bad = 0
    gts: dict[str, GroundTruth] = {}
    for e in episodes:
        if not e.constraints:
            continue
        gt = gts.setdefault(e.map_name, GroundTruth(ds.world(e.map_name).objects))
        checked += 1
        if not singles_out(parse_constraints(e.constraints), gt, e.object_id):
            bad += 1
            report["problems"].append(f"{e.episode_id}: its description does not single out its target")
    report["descriptions_checked"] = checked
    report["descriptions_ambiguous"] = bad
    manifest = root / "manifest.json"
    synthetic = manifest.is_file() and str(read_json(manifest, root).get("generator", "")).startswith("geonav")
    if inventory is None:
        report["checksums"] = []
        report["checksums_note"] = f"no {INVENTORY_NAME} found: SHA-256 not checked"
    elif synthetic:
        why = "synthetic dataset: the inventory lists the official CityNav files"
        report["checksums"] = [
            {"file": r["file"], "status": "skipped", "why": why} for r in checksums(root, inventory, compare=False)
        ]
        report["inventory"] = str(inventory)
    else:
        rows = checksums(root, inventory)
        report["checksums"] = rows
        report["inventory"] = str(inventory)
        for r in rows:
            if r["status"] == "mismatch":
                report["problems"].append(f"{r['file']}: SHA-256 {r['sha256'][:12]}… expected {r['expected'][:12]}…")
    report["ok"] = not report["problems"]
    return report
