"""The failure taxonomy: grounding-aware landmarks and the wrong-node sub-modes."""

from __future__ import annotations

from typing import Any

from services.bench.taxonomy import Truth, classify
from services.reasoner.parsing.landmarks import LandmarkGrounder

TARGET = (100.0, 100.0)


def _truth(landmarks: tuple[str, ...] = ("Walsall Road",)) -> Truth:
    return Truth(TARGET, "car", landmarks, 10.0, LandmarkGrounder(["Walsall Road", "Regina Drive"]))


def _run(parsed: dict[str, Any], chosen: tuple[float, float], node_colour: str = "red") -> dict[str, Any]:
    plan = {"kind": "plan", "data": {"parsed": parsed}}
    decision = {"kind": "decision", "data": {"target": list(chosen)}}
    node = {"layer": "object", "object_type": "car", "position": list(TARGET), "bbox": [98, 99, 102, 101]}
    node["color"] = node_colour
    return {
        "view": {"status": "finished", "metrics": {"success": False}},
        "trace": {"entries": [plan, decision]},
        "trajectory": {"points": [{"pose": [100.0, 90.0, 60.0, 0.0]}]},
        "hsg": {"nodes": [node]},
    }


def _parsed(**kw: Any) -> dict[str, Any]:
    base: dict[str, Any] = {"primary_landmark": "Walsall Road", "target": {"class": "car", "colors": ["red"]}}
    return {**base, "op_chain": [], **kw}


def test_a_repaired_landmark_name_is_not_a_wrong_landmark():
    run = _run(_parsed(primary_landmark="Walsall Road"), (200.0, 200.0))
    assert classify(_truth(("walsell road",)), **run) == "wrong_node"
    run = _run(_parsed(primary_landmark="Regina Drive"), (200.0, 200.0))
    assert classify(_truth(("walsell road",)), **run) == "wrong_landmark"


def test_a_detected_target_of_another_colour_is_colour_filtered():
    run = _run(_parsed(), (200.0, 200.0), node_colour="gray")
    assert classify(_truth(), **run) == "colour_filtered"


def test_a_neighbour_after_a_count_is_counted_wrong():
    chain = [{"method": "select_ordinal", "args": [3, "west", "row"], "kwargs": {}}]
    run = _run(_parsed(op_chain=chain), (125.0, 100.0))
    assert classify(_truth(), **run) == "counted_wrong"


def test_a_relation_the_chain_could_not_carry_is_relation_dropped():
    run = _run(_parsed(unused=[{"kind": "behind", "reason": "no op"}]), (200.0, 200.0))
    assert classify(_truth(), **run) == "relation_dropped"


def test_close_enough_is_the_controller():
    assert classify(_truth(), **_run(_parsed(), (110.0, 100.0))) == "controller"


def test_the_ground_level_is_the_one_the_dataset_loader_reads(tmp_path):
    """A map as the CityNav release ships it (an orthophoto and a metadata entry, none of our own
    rgbd/<map>.json) takes its ground level from the metadata, as the simulator flew it."""
    import json

    from services.bench.taxonomy import GroundTruth
    from services.simulator.datasets.citynav import METADATA_FILE, CityNavDataset
    from services.simulator.datasets.writer import write_dataset
    from services.simulator.synth.generate import SyntheticDataset

    world = write_dataset(SyntheticDataset(seed=11, blocks=1, size_m=200.0), tmp_path / "w")
    ds = CityNavDataset(world)
    name = ds.map_names()[0]
    b = ds.world(name).bounds
    bounds = {"x_min": b.x_min, "y_min": b.y_min, "x_max": b.x_max, "y_max": b.y_max}
    (world / "rgbd" / f"{name}.json").unlink()  # the release layout: no georeference of ours
    (world / METADATA_FILE).write_text(json.dumps({"maps": {name: {"ground_level_m": 50.0, "bounds_m": bounds}}}))
    episode = next(e for e in CityNavDataset(world).episodes() if e.map_name == name)
    assert GroundTruth(world).of(episode.episode_id).ground_level == 50.0
