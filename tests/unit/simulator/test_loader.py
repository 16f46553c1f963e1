"""The CityNav loader: a real-release layout, de-duplication, and bad files named precisely."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from services.simulator.datasets.citynav import CityNavDataset
from services.simulator.datasets.files import safe_child, safe_name
from shared.errors import DatasetError, NotFound
from shared.schemas.vocab import Difficulty, LandmarkCategory, ObjectClass, Split

MAP = "birmingham_block_5"


def write(path: Path, data: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))


def obj(oid, name, otype, pos, dim, contour=None):
    rec = {
        "map_name": MAP,
        "id": oid,
        "name": name,
        "object_type": otype,
        "position": pos,
        "dimension": dim,
        "descriptions": ["a thing"],
    }
    if contour is not None:
        rec["contour"] = contour
    return rec


def traj(obj_id, ann, pose, desc="The red car on Walsall Road."):
    return {
        "area": "birmingham",
        "block": 5,
        "object_ids": [obj_id],
        "ann_ids": [ann],
        "descriptions": [desc],
        "trajectory": [pose, [pose[0] + 1, pose[1], pose[2], 0, 0]],
        "marker_positions": [[0, 0, 0]],
        "target_positions": [[0, 0, 0]],
        "total_score": 3,
        "dist_marker_to_target": 2.0,
        "split": "val_unseen",
    }


@pytest.fixture
def real_layout(tmp_path: Path) -> Path:
    """A CityNav-release-like directory: no rgbd/<map>.json, bounds from citynav_map_metadata.json."""
    root = tmp_path / "citynav"
    big = [[0, -4], [100, -4], [100, 4], [0, 4]]
    small = [[0, -1], [10, -1], [10, 1], [0, 1]]
    write(
        root / "cityrefer" / "objects.json",
        {
            MAP: {
                "1": obj(1, "Walsall Road", "TrafficRoad", [50, 0, 10], [100, 8, 0.1], big),
                "2": obj(2, "Walsall Road", "TrafficRoad", [5, 0, 10], [10, 2, 0.1], small),
                "3": obj(3, "NCF Distribution", "Building", [50, 30, 15], [20, 10, 10]),
                "7": obj(7, "", "Car", [20, 1, 11], [4.5, 2, 1.5]),
            }
        },
    )
    write(
        root / "citynav" / "citynav_val_unseen.json",
        [
            traj(7, 0, [80.0, 60.0, 99.0, 3.0, 4.0, 0.5]),  # 6-tuple: x, y, z, dx, dy, dz
            traj(7, 1, [20.0, 70.0, 99.0, 1.0, 0.0]),  # 5-tuple: yaw
        ],
    )
    write(root / "citynav" / "citynav_val_unseen_hard.json", [traj(7, 1, [20.0, 70.0, 99.0, 1.0, 0.0])])
    write(
        root / "citynav_map_metadata.json",
        {"maps": {MAP: {"ground_level_m": 10.0, "bounds_m": {"x_min": 0, "y_min": -10, "x_max": 100, "y_max": 70}}}},
    )
    (root / "rgbd").mkdir()
    cv2.imwrite(str(root / "rgbd" / f"{MAP}.png"), np.full((80, 100, 3), 90, np.uint8))
    return root


def test_real_release_layout(real_layout):
    ds = CityNavDataset(real_layout)
    assert ds.map_names() == [MAP]
    w = ds.world(MAP)
    assert w.ppm == pytest.approx(1.0) and w.ground_level == 10.0
    assert w.raster().shape == (80, 100, 3)
    road = next(lm for lm in w.landmarks if lm.name == "Walsall Road")
    assert len(w.landmarks) == 2 and road.category is LandmarkCategory.ROAD
    assert max(p.x for p in road.polygon) == 100  # the larger duplicate won
    ncf = next(lm for lm in w.landmarks if lm.name == "NCF Distribution")
    assert len(ncf.polygon) == 4 and min(p.x for p in ncf.polygon) == 40  # bbox from position ± dimension/2
    assert w.object(7).object_class is ObjectClass.CAR
    e0, e1 = ds.episode(f"{MAP}:7:0"), ds.episode(f"{MAP}:7:1")
    assert e0.start_pose.z == 60.0  # fix_altitude: ground + 50, not the human z
    assert e0.start_pose.yaw == pytest.approx(math.atan2(4.0, 3.0))
    assert e1.start_pose.yaw == 1.0
    assert e0.target_position == (20.0, 1.0)  # CityRefer object position, not target_positions
    assert e1.difficulty is Difficulty.HARD  # from the per-difficulty file
    assert e0.difficulty is Difficulty.EASY  # no file entry: by distance (~87 m)
    assert e0.split is Split.VAL_UNSEEN and e0.reference_length_m is None


def copy(world_dir: Path, tmp_path: Path) -> Path:
    out = tmp_path / "w"
    shutil.copytree(world_dir, out)
    return out


def test_corrupt_json_names_the_file(world_dir, tmp_path):
    root = copy(world_dir, tmp_path)
    (root / "cityrefer" / "objects.json").write_text('{"synthetic_block_0": {')
    with pytest.raises(DatasetError, match=r"cityrefer/objects\.json: not valid JSON"):
        CityNavDataset(root)


def test_bad_field_names_file_record_and_field(world_dir, tmp_path):
    root = copy(world_dir, tmp_path)
    path = root / "cityrefer" / "objects.json"
    data = json.loads(path.read_text())
    data["synthetic_block_0"]["5"]["position"] = [1.0, 2.0]
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError) as err:
        CityNavDataset(root)
    assert "cityrefer/objects.json record synthetic_block_0/5 field 'position'" in str(err.value)


def test_bad_trajectory_is_named(world_dir, tmp_path):
    root = copy(world_dir, tmp_path)
    path = root / "citynav" / "citynav_val_unseen.json"
    data = json.loads(path.read_text())
    data[0]["trajectory"][0] = [1, 2, 3, 4]
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError, match=r"citynav_val_unseen\.json record 0 field 'trajectory'.*4 values"):
        CityNavDataset(root)


def test_corrupt_png_names_the_file(world_dir, tmp_path):
    root = copy(world_dir, tmp_path)
    (root / "rgbd" / "synthetic_block_0.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    ds = CityNavDataset(root)
    with pytest.raises(DatasetError, match=r"rgbd/synthetic_block_0\.png: not a readable PNG"):
        ds.world("synthetic_block_0").raster()


def test_map_names_cannot_escape_the_root(world_dir, tmp_path):
    root = copy(world_dir, tmp_path)
    path = root / "cityrefer" / "objects.json"
    data = json.loads(path.read_text())
    data["../../etc"] = data.pop("synthetic_block_0")
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError, match="invalid map name"):
        CityNavDataset(root)
    geo = root / "rgbd" / "synthetic_block_1.json"
    g = json.loads(geo.read_text())
    g["image"] = "../../secret.png"
    data["synthetic_block_0"] = data.pop("../../etc")
    path.write_text(json.dumps(data))
    geo.write_text(json.dumps(g))
    with pytest.raises(DatasetError, match="not a plain file name"):
        CityNavDataset(root)


@pytest.mark.parametrize("name", ["..", "../x", "/etc/passwd", "a/b", "%2e%2e", ".hidden", "", "a" * 200])
def test_safe_name_rejects_escapes(name, tmp_path):
    with pytest.raises(NotFound):
        safe_name(name)
    with pytest.raises(NotFound):
        safe_child(tmp_path, name)


def test_missing_directory_and_unknown_names(tmp_path, dataset):
    with pytest.raises(DatasetError, match="does not exist"):
        CityNavDataset(tmp_path / "nope")
    with pytest.raises(NotFound):
        dataset.world("..")
    with pytest.raises(NotFound):
        dataset.episode("synthetic_block_0:99999:0")
