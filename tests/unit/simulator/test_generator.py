"""The synthetic generator: determinism, splits, difficulties, start poses, checked descriptions."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import pytest
from rapidfuzz import fuzz

from services.simulator.datasets.writer import write_dataset
from services.simulator.synth.checker import RELATION_KINDS, GroundTruth, parse_constraints, singles_out
from services.simulator.synth.describe import N_PATTERNS, USED_RELATIONS
from services.simulator.synth.generate import SyntheticDataset, block_roles
from services.simulator.synth.sizes import load_sizes
from shared.errors import ConfigError, InvalidInput
from shared.schemas.vocab import Color, Difficulty, ObjectClass, Split, difficulty_of


def digests(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_same_seed_gives_identical_bytes(tmp_path, world_dir):
    again = SyntheticDataset(seed=11, blocks=2, size_m=300.0, mpp=0.25, sizes_path=None)
    out = write_dataset(again, tmp_path / "again")
    assert digests(out) == digests(world_dir)


def test_another_seed_gives_another_city(tmp_path):
    a = SyntheticDataset(seed=1, blocks=1, size_m=200.0, mpp=0.5, sizes_path=None)
    b = SyntheticDataset(seed=2, blocks=1, size_m=200.0, mpp=0.5, sizes_path=None)
    assert [o.name for o in a.world(a.map_names()[0]).objects if o.name] != [
        o.name for o in b.world(b.map_names()[0]).objects if o.name
    ]


def test_layout_and_files(world_dir):
    names = set(digests(world_dir))
    assert {"cityrefer/objects.json", "cityrefer/processed_descriptions.json", "manifest.json"} <= names
    for split in ("train_seen", "val_seen", "val_unseen", "test_unseen"):
        assert f"citynav/citynav_{split}.json" in names
        for d in ("easy", "medium", "hard"):
            assert f"citynav/citynav_{split}_{d}.json" in names
    for m in ("synthetic_block_0", "synthetic_block_1"):
        assert {f"rgbd/{m}.png", f"rgbd/{m}.json", f"rgbd/{m}_height.png"} <= names


def test_unseen_blocks_are_never_in_train(dataset):
    train_maps = {e.map_name for e in dataset.episodes(split=Split.TRAIN)}
    unseen_maps = {e.map_name for s in (Split.VAL_UNSEEN, Split.TEST_UNSEEN) for e in dataset.episodes(split=s)}
    assert train_maps and unseen_maps and not train_maps & unseen_maps
    assert block_roles(4) == ["seen", "seen", "val_unseen", "test_unseen"]
    assert block_roles(1) == ["seen"]


def test_episode_starts_and_difficulties(dataset):
    eps = dataset.episodes()
    assert len(eps) >= 40
    assert {e.difficulty for e in eps} == set(Difficulty)
    for e in eps:
        w = dataset.world(e.map_name)
        s = e.start_pose
        assert w.bounds.contains(s.x, s.y)
        assert s.z - w.ground_level == pytest.approx(50.0)
        assert math.degrees(s.yaw) % 30.0 == pytest.approx(0.0, abs=1e-3) or math.degrees(
            s.yaw
        ) % 30.0 == pytest.approx(30.0, abs=1e-3)
        dist = math.hypot(s.x - e.target_position.x, s.y - e.target_position.y)
        assert e.difficulty is difficulty_of(dist)
        assert e.reference_length_m is not None and e.reference_length_m >= dist - 2.5
        assert e.episode_id == f"{e.map_name}:{e.object_id}:{e.description_id}"


def test_every_description_singles_out_its_target(dataset):
    gts = {m: GroundTruth(dataset.world(m).objects) for m in dataset.map_names()}
    classes = set()
    for e in dataset.episodes():
        gt = gts[e.map_name]
        assert e.constraints, e.episode_id
        assert singles_out(parse_constraints(e.constraints), gt, e.object_id), e.instruction
        classes.add(gt.by_id[e.object_id].object_class)
    assert classes <= {ObjectClass.CAR, ObjectClass.VAN_TRUCK, ObjectClass.BUILDING, ObjectClass.PARKING_LOT}
    assert {ObjectClass.CAR, ObjectClass.BUILDING} <= classes


def test_descriptions_name_their_landmark_and_use_colour_words(dataset):
    colour_words = {"gray", "grey", "dark red", "dark-red", "navy", "light-blue"} | {
        c.value.replace("_", " ") for c in Color
    }
    for e in dataset.episodes():
        assert e.landmark_names, e.episode_id
        text = e.instruction.lower()
        # the anchoring landmark is in the text, maybe lower-cased or with one typo
        best = max(fuzz.partial_ratio(n.lower(), text) for n in e.landmark_names)
        assert best >= 85, (e.instruction, e.landmark_names)
        gt_class = dataset.world(e.map_name).object(e.object_id).object_class
        if gt_class is not ObjectClass.PARKING_LOT:
            assert any(w in text for w in colour_words), e.instruction


def test_template_and_relation_counts():
    assert N_PATTERNS >= 30
    assert len(USED_RELATIONS) >= 12
    assert set(USED_RELATIONS) <= {k.value for k in RELATION_KINDS}


def test_bad_generator_arguments():
    with pytest.raises(InvalidInput, match="blocks"):
        SyntheticDataset(blocks=0)
    with pytest.raises(InvalidInput, match="size-m"):
        SyntheticDataset(size_m=50.0)
    with pytest.raises(InvalidInput, match="mpp"):
        SyntheticDataset(mpp=3.0)
    with pytest.raises(InvalidInput, match="seed"):
        SyntheticDataset(seed=-1)


def test_writer_refuses_a_non_empty_directory(tmp_path, synth):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "f").write_text("keep me")
    with pytest.raises(ConfigError, match="not empty"):
        write_dataset(synth, tmp_path / "x")


def test_sizes_from_csv_and_builtin(tmp_path):
    csv = tmp_path / "bbox_size.csv"
    rows = ["index,x_len,y_len,z_len,label_id"] + [f"{i},{4.0 + i * 0.01},{1.8},{1.5},9" for i in range(30)]
    csv.write_text("\n".join(rows))
    table = load_sizes(csv)
    assert table.source.startswith("bbox_size.csv sha256:")
    assert table.boxes[9].shape == (30, 3)
    assert load_sizes(None).source == "builtin"
