"""The CityNav release as shipped: GeoTIFF georeference, optional metadata, errors that name file and tag."""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from services.cli.main import main
from services.simulator.datasets.citynav import CityNavDataset
from services.simulator.datasets.writer import write_dataset
from services.simulator.loading import load_dataset
from services.simulator.synth.generate import SyntheticDataset
from shared.errors import DatasetError
from shared.settings import SimulatorSettings
from tests.support.release import NODATA_ROWS, release_from, set_tag

MAP = "birmingham_block_5"
TIF = f"rgbd/{MAP}.tif"


@pytest.fixture(scope="module")
def synth() -> SyntheticDataset:
    """``geonav world generate --seed 3 --blocks 1 --size-m 160`` at the release's 0.1 m per pixel."""
    return SyntheticDataset(seed=3, blocks=1, size_m=160.0, mpp=0.1)


@pytest.fixture(scope="module")
def release(synth: SyntheticDataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("release")
    return release_from(write_dataset(synth, base / "generated"), base / "citynav")


@pytest.fixture
def copy(release: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(release, tmp_path / "citynav"))


def metadata(root: Path, x_min: float = 0.0, ground: float = 12.5) -> None:
    bounds = {"x_min": x_min, "y_min": 0.0, "x_max": 160.0, "y_max": 160.0}
    doc = {"maps": {MAP: {"ground_level_m": ground, "bounds_m": bounds}}}
    (root / "citynav_map_metadata.json").write_text(json.dumps(doc))


def test_release_layout_is_what_the_release_ships(release):
    files = sorted(str(p.relative_to(release)) for p in release.rglob("*") if p.is_file())
    assert f"rgbd/{MAP}.png" in files and TIF in files
    assert not [f for f in files if f.startswith("rgbd/") and f.endswith(".json")]
    assert "manifest.json" not in files and "citynav_map_metadata.json" not in files


def test_loads_from_geotiff_tags_without_metadata(release, synth, caplog):
    caplog.set_level(logging.INFO, logger="geonav.simulator.citynav")
    ds = CityNavDataset(release)
    assert ds.map_names() == [MAP]
    w = ds.world(MAP)
    assert tuple(w.bounds) == pytest.approx((0.0, 0.0, 160.0, 160.0))
    assert w.ppm == pytest.approx(10.0)
    truth = synth.world("synthetic_block_0")
    assert w.ground_level == pytest.approx(truth.ground_level, abs=0.01)  # 2nd percentile of the height cells
    assert "from its height cells" in caplog.text and TIF in caplog.text
    assert w.raster().shape == (1600, 1600, 3)
    assert len(ds.episodes()) == len(synth.episodes())
    e = ds.episodes()[0]
    assert e.map_name == MAP and e.start_pose.z == pytest.approx(w.ground_level + 50.0)
    height = w.height()
    assert height is not None and height.shape == (1600, 1600)
    assert float(height[:NODATA_ROWS].max()) == 0.0  # the −1 nodata fill is not terrain
    assert float(height.max()) == pytest.approx(max(o.dimensions[2] for o in truth.objects), abs=0.5)


def test_model_transformation_tag_gives_the_same_georeference(release, tmp_path):
    alt = release_from_transformation(release, tmp_path)
    w = CityNavDataset(alt).world(MAP)
    assert tuple(w.bounds) == pytest.approx((0.0, 0.0, 160.0, 160.0)) and w.ppm == pytest.approx(10.0)


def release_from_transformation(release: Path, tmp_path: Path) -> Path:
    out = Path(shutil.copytree(release, tmp_path / "t"))
    tif = out / TIF
    set_tag(tif, 33550, "d", None)
    set_tag(tif, 33922, "d", None)
    matrix = (0.1, 0.0, 0.0, 0.0, 0.0, -0.1, 0.0, 160.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    set_tag(tif, 34264, "d", matrix)
    return out


def test_metadata_ground_level_wins_when_present(copy, caplog):
    metadata(copy, x_min=0.1)  # one pixel off: agrees
    caplog.set_level(logging.INFO, logger="geonav.simulator.citynav")
    w = CityNavDataset(copy).world(MAP)
    assert w.ground_level == 12.5 and w.bounds.x_min == pytest.approx(0.0)  # bounds from the tags
    assert "ground level 12.50 m from citynav_map_metadata.json" in caplog.text


def test_metadata_contradicting_the_tags_is_one_line_naming_both(copy):
    metadata(copy, x_min=5.0)
    with pytest.raises(DatasetError) as err:
        CityNavDataset(copy)
    msg = err.value.message
    assert "\n" not in msg
    assert msg.startswith(f"citynav_map_metadata.json record {MAP} field 'bounds_m.x_min'")
    assert "5.000" in msg and "0.000" in msg and TIF in msg


def test_explicit_metadata_file_must_exist(copy):
    with pytest.raises(DatasetError, match="file is missing"):
        CityNavDataset(copy, metadata_file=copy / "nope.json")


@pytest.mark.parametrize(
    ("code", "dtype", "value", "field", "why"),
    [
        (33550, "d", None, "ModelPixelScale (33550)", "no georeference"),
        (33550, "d", (-0.1, 0.1, 0.0), "ModelPixelScale (33550)", "positive"),
        (33550, "d", (0.1, 0.2, 0.0), "ModelPixelScale (33550)", "not square"),
        (33550, "d", (0.1,), "ModelPixelScale (33550)", "has 1 values"),
        (33922, "d", (0.0, 0.0, 0.0, 1.0, 2.0), "ModelTiepoint (33922)", "multiple of 6"),
        (33922, "d", (0.0, 0.0, 0.0, float("nan"), 2.0, 0.0), "ModelTiepoint (33922)", "non-finite"),
        (33550, "s", "0.1 0.1", "ModelPixelScale (33550)", "expected numbers"),
        (42113, "s", "none", "GDAL_NODATA (42113)", "expected a number"),
        (34735, "H", (1, 1, 0, 5, 1025, 0, 1, 1), "GeoKeyDirectory (34735)", "declares 5 keys"),
    ],
)
def test_malformed_geotiff_names_file_and_tag(copy, code, dtype, value, field, why):
    set_tag(copy / TIF, code, dtype, value)
    with pytest.raises(DatasetError) as err:
        CityNavDataset(copy)
    msg = err.value.message
    assert msg.startswith(f"{TIF} field '{field}'") and why in msg and "\n" not in msg


def test_rotated_transformation_is_refused(release, tmp_path):
    out = release_from_transformation(release, tmp_path)
    set_tag(out / TIF, 34264, "d", (0.1, 0.01, 0.0, 0.0, 0.0, -0.1, 0.0, 160.0, *([0.0] * 7), 1.0))
    with pytest.raises(DatasetError, match=r"field 'ModelTransformation \(34264\)': rotated"):
        CityNavDataset(out)


def test_unreadable_geotiff_names_the_file(copy):
    (copy / TIF).write_bytes(b"II*\x00not a tiff at all")
    with pytest.raises(DatasetError, match=rf"^{TIF}: not a readable GeoTIFF file"):
        CityNavDataset(copy)


def test_no_geotiff_and_no_metadata_names_the_missing_file(copy):
    (copy / TIF).unlink()
    with pytest.raises(DatasetError, match=rf"^{TIF}: file is missing: map {MAP} has no georeference"):
        CityNavDataset(copy)


def test_metadata_alone_still_works_without_geotiff(copy):
    (copy / TIF).unlink()
    metadata(copy, ground=9.0)
    w = CityNavDataset(copy).world(MAP)
    assert w.ground_level == 9.0 and w.ppm == pytest.approx(10.0) and w.height() is None


@pytest.mark.parametrize(("index", "field"), [(3, "trajectory"), (4, "object_ids")])
def test_episode_outside_the_map_names_the_record(copy, index, field):
    path = copy / "citynav" / "citynav_train_seen.json"
    trajs = json.loads(path.read_text())
    if field == "trajectory":
        trajs[index]["trajectory"][0][:2] = [400.0, 80.0]
    else:
        objects_path = copy / "cityrefer" / "objects.json"
        objects = json.loads(objects_path.read_text())
        objects[MAP][str(trajs[index]["object_ids"][0])]["position"][:2] = [-50.0, 80.0]
        objects_path.write_text(json.dumps(objects))
    path.write_text(json.dumps(trajs))
    with pytest.raises(DatasetError) as err:
        CityNavDataset(copy)
    msg = err.value.message
    assert f"record {index} field '{field}'" in msg and "lies outside map" in msg


def test_world_verify_accepts_the_release(release, tmp_path, capsys):
    inventory = tmp_path / "inventory.json"
    inventory.write_text(json.dumps({"input_sha256": []}))
    assert main(["world", "verify", str(release), "--inventory", str(inventory)]) == 0
    out = capsys.readouterr().out
    assert "loaded 1 maps" in out and "verify: OK" in out


def test_world_verify_reports_a_broken_geotiff_in_one_line(copy, tmp_path, capsys):
    set_tag(copy / TIF, 33922, "d", None)
    inventory = tmp_path / "inventory.json"
    inventory.write_text(json.dumps({"input_sha256": []}))
    assert main(["world", "verify", str(copy), "--inventory", str(inventory)]) == 1
    err = capsys.readouterr().err
    assert f"problem: {TIF} field 'ModelTiepoint (33922)'" in err


def test_perception_eval_on_the_release(release, capsys):
    assert main(["perception", "eval", "--world", str(release), "--frames", "5", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == 5


def test_the_simulator_and_bench_loading_path_accepts_the_release(release):
    """``geonav bench nav --world DIR`` hands DIR to the simulator, which loads it like this."""
    settings = SimulatorSettings(world_dir=release, generate_if_missing=False, preload_rasters=True)
    ds = load_dataset(settings)
    assert ds.map_names() == [MAP] and ds.episodes()
    assert np.asarray(ds.world(MAP).raster()).shape == (1600, 1600, 3)


def test_readiness_reason_round_trips_the_load_failure():
    from services.simulator.readiness import WORLD_CHECK, load_failure, world_readiness

    reason = world_readiness(f"{TIF} field 'ModelTiepoint (33922)': no\ngeoreference", loaded=False)
    assert reason is not None and "\n" not in reason
    assert load_failure([f"{WORLD_CHECK}: {reason}", "bus: no router connection"]) == (
        f"{TIF} field 'ModelTiepoint (33922)': no georeference"
    )
    assert load_failure([f"{WORLD_CHECK}: {world_readiness(None, loaded=False)}"]) is None
    assert world_readiness(None, loaded=True) is None
