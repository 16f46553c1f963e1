"""Writing a synthetic dataset in the CityNav file layout (byte-identical for the same seed).

::

    DIR/manifest.json                                 generator, seed, size source, template counts
    DIR/cityrefer/objects.json                        {map: {id: object}}: landmarks and objects
    DIR/cityrefer/processed_descriptions.json         {map: {id: [{target, landmarks, surroundings, constraints}]}}
    DIR/citynav/citynav_<split>[_<difficulty>].json   MTurk-style trajectories (train is "train_seen")
    DIR/rgbd/<map>.png, <map>.json, <map>_height.png  orthophoto, georeference, height (cm, uint16)

The directory is written under ``DIR.partial`` and renamed at the end, so an interrupted run never
leaves a half-written dataset that a later start would try to load.
"""

from __future__ import annotations

import itertools
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from services.simulator.datasets.files import dump_json, write_bytes
from services.simulator.synth.describe import N_PATTERNS, USED_RELATIONS
from services.simulator.synth.generate import AREA, HEIGHT_PPM, SyntheticBlock, SyntheticDataset
from services.simulator.teacher import teacher_path
from services.simulator.world import DatasetEpisode, GroundTruthObject
from shared.errors import ConfigError
from shared.schemas.vocab import Difficulty, Split

GENERATOR = "geonav-synthetic"
GENERATOR_VERSION = 1
PNG_LEVEL = 2

#: File stem of each split (CityNav names the training split "train_seen").
SPLIT_FILES = {
    Split.TRAIN: "train_seen",
    Split.VAL_SEEN: "val_seen",
    Split.VAL_UNSEEN: "val_unseen",
    Split.TEST_UNSEEN: "test_unseen",
}


def split_file(split: Split, difficulty: Difficulty | None = None) -> str:
    suffix = f"_{difficulty.value}" if difficulty is not None else ""
    return f"citynav_{SPLIT_FILES[split]}{suffix}.json"


def _r(v: float) -> float:
    return round(float(v), 3)


def _object_record(o: GroundTruthObject, map_name: str, texts: list[str]) -> dict[str, Any]:
    rec: dict[str, Any] = {
        "map_name": map_name,
        "id": o.id,
        "name": o.name,
        "object_type": o.object_type,
        "position": [_r(o.position.x), _r(o.position.y), _r(o.z)],
        "dimension": [_r(d) for d in o.dimensions],
        "descriptions": texts,
        "contour": [[_r(p.x), _r(p.y)] for p in o.polygon],
        "yaw": round(o.yaw, 4),
        "attributes": dict(o.attributes),
    }
    if o.category is not None:
        rec["category"] = o.category.value
    return rec


def _trajectory_record(e: DatasetEpisode, target_z: float, ground: float) -> dict[str, Any]:
    path = teacher_path(e.start_pose.xy, e.target_position)
    z = _r(e.start_pose.z)
    poses = [[_r(e.start_pose.x), _r(e.start_pose.y), z, round(e.start_pose.yaw, 6), 0.0]]
    for a, b in itertools.pairwise(path):
        poses.append([_r(b.x), _r(b.y), z, round(math.atan2(b.y - a.y, b.x - a.x), 6), 0.0])
    marker = path[-1]
    return {
        "area": AREA,
        "block": e.map_name.rsplit("_", 1)[1],
        "object_ids": [e.object_id],
        "ann_ids": [e.description_id],
        "descriptions": [e.instruction],
        "trajectory": poses,
        "marker_positions": [[_r(marker.x), _r(marker.y), _r(ground + 1.0)]],
        "target_positions": [[_r(e.target_position.x), _r(e.target_position.y), _r(target_z)]],
        "total_score": 1.0,
        "dist_marker_to_target": _r(math.hypot(marker.x - e.target_position.x, marker.y - e.target_position.y)),
        "split": SPLIT_FILES[e.split],
        "dist_start_to_target": _r(
            math.hypot(e.start_pose.x - e.target_position.x, e.start_pose.y - e.target_position.y)
        ),
        "reference_length_m": e.reference_length_m,
    }


def _georef(block: SyntheticBlock, ppm: float) -> dict[str, Any]:
    b = block.scene.bounds
    name = block.scene.map_name
    return {
        "map_name": name,
        "bounds": {"x_min": _r(b.x_min), "y_min": _r(b.y_min), "x_max": _r(b.x_max), "y_max": _r(b.y_max)},
        "ppm": ppm,
        "ground_level": block.scene.ground_level,
        "image": f"{name}.png",
        "height": {"file": f"{name}_height.png", "ppm": HEIGHT_PPM, "scale_m": 0.01},
    }


def _png(img: np.ndarray[Any, Any], rgb: bool) -> bytes:
    data = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if rgb else img
    ok, buf = cv2.imencode(".png", data, [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL])
    if not ok:
        raise ConfigError("could not encode a PNG")
    return bytes(buf.tobytes())


def write_dataset(
    ds: SyntheticDataset, out: Path, *, force: bool = False, progress: Callable[[str], None] | None = None
) -> Path:
    """Write ``ds`` to ``out`` (which must not exist unless ``force``); returns ``out``."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not force:
        raise ConfigError(f"{out} exists and is not empty (use --force to replace it)")
    tmp = out.with_name(f"{out.name}.partial-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    objects: dict[str, Any] = {}
    processed: dict[str, Any] = {}
    by_split: dict[Split, list[tuple[DatasetEpisode, dict[str, Any]]]] = {s: [] for s in Split}
    for block in ds.blocks:
        name = block.scene.map_name
        if progress:
            progress(f"writing {name}")
        texts = {oid: [d.text for d in descs] for oid, descs in block.descriptions.items()}
        objects[name] = {str(o.id): _object_record(o, name, texts.get(o.id, [])) for o in block.objects}
        processed[name] = {
            str(oid): [
                {
                    "target": d.target_phrase,
                    "landmarks": d.landmarks,
                    "surroundings": d.surroundings,
                    "constraints": [c.to_json() for c in d.constraints],
                }
                for d in descs
            ]
            for oid, descs in sorted(block.descriptions.items())
        }
        by_id = {o.id: o for o in block.objects}
        for e in block.episodes:
            by_split[e.split].append((e, _trajectory_record(e, by_id[e.object_id].z, block.scene.ground_level)))
        write_bytes(tmp / "rgbd" / f"{name}.png", _png(block.raster, rgb=True))
        write_bytes(tmp / "rgbd" / f"{name}_height.png", _png(block.height_cm, rgb=False))
        write_bytes(tmp / "rgbd" / f"{name}.json", dump_json(_georef(block, ds.ppm)))
    write_bytes(tmp / "cityrefer" / "objects.json", dump_json(objects))
    write_bytes(tmp / "cityrefer" / "processed_descriptions.json", dump_json(processed))
    for split, items in by_split.items():
        write_bytes(tmp / "citynav" / split_file(split), dump_json([r for _, r in items]))
        for diff in Difficulty:
            sub = [r for e, r in items if e.difficulty is diff]
            write_bytes(tmp / "citynav" / split_file(split, diff), dump_json(sub))
    manifest = {
        "generator": GENERATOR,
        "version": GENERATOR_VERSION,
        "seed": ds.seed,
        "blocks": ds.n_blocks,
        "size_m": ds.size_m,
        "mpp": ds.mpp,
        "family": ds.combo.family,
        "style": ds.combo.style,
        "voice": ds.combo.voice,
        "held_out": ds.combo.held_out,
        "sizes_source": ds.sizes.source,
        "maps": [b.scene.map_name for b in ds.blocks],
        "episodes": {s.value: len(v) for s, v in by_split.items()},
        "templates": N_PATTERNS,
        "relation_types": USED_RELATIONS,
    }
    write_bytes(tmp / "manifest.json", dump_json(manifest))
    if out.exists() and force:
        if out.is_dir():
            shutil.rmtree(out)
        else:
            out.unlink()
    try:
        os.replace(tmp, out)
    except OSError:
        if not (out / "manifest.json").exists():
            raise
        shutil.rmtree(tmp)  # another process finished the same world first; keep theirs
    return out
