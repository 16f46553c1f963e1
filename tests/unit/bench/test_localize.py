"""``geonav bench localize``: its core runs on a small generated world and reports what it promises.

Not an accuracy test (accuracy is the benchmark, docs/benchmarks/localize.md): it checks that every
episode is scored, that the ground-truth graph holds every object, that the summary is broken down by
constraint kind and template, and the CLI's input errors.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from services.bench.localize import (
    LocalizePlan,
    anchor_of,
    build_graph,
    detection_of,
    markdown,
    run_localize,
    score_dataset,
    summarise,
    template_of,
)
from services.cli.main import main
from services.reasoner.parsing import InstructionParser
from services.simulator.datasets.writer import write_dataset
from services.simulator.synth.generate import SyntheticDataset
from shared.schemas import ObjectClass, Split


@pytest.fixture(scope="module")
def tiny() -> SyntheticDataset:
    return SyntheticDataset(seed=11, blocks=1, size_m=200.0)


def test_the_ground_truth_graph_holds_every_object(tiny):
    world = next(tiny.worlds())
    gtg = build_graph(world)
    usable = [o for o in world.objects if detection_of(o) is not None]
    assert len(gtg.node_of) == len(usable) == len(gtg.graph.objects)
    assert len(gtg.graph.landmarks) == len(world.landmarks)
    some = next(o for o in usable if o.object_class is ObjectClass.CAR)
    colour = gtg.graph.node(gtg.node_of[some.id]).color
    assert colour is not None and colour.value == some.attr("color")


def test_the_core_scores_every_episode(tiny):
    rows = score_dataset(tiny, InstructionParser(), split=None, limit=12)
    assert len(rows) == 12
    for r in rows:
        assert r.template.split(":")[0] in ("vehicle", "building", "lot") and r.kinds
        assert r.chain.startswith(("get_geonode_by_name", "filter_by_class")) and r.query_ms >= 0
        assert r.success == (r.distance_m is not None and r.distance_m <= 20.0)
    summary = summarise(rows)
    assert summary["all"]["n"] == 12 and set(summary["by_kind"]) == {k for r in rows for k in r.kinds}
    assert sum(b["n"] for b in summary["by_template"].values()) == 12
    text = markdown(summary)
    assert "| constraint kind |" in text and "| template |" in text and "Query latency" in text


def test_the_radius_variant_keeps_only_what_is_near_the_anchor(tiny):
    full = score_dataset(tiny, InstructionParser(), split=Split.TRAIN, limit=3)
    near = score_dataset(tiny, InstructionParser(), split=Split.TRAIN, radius_m=30.0, limit=3)
    assert [r.episode_id for r in near] == [r.episode_id for r in full]
    assert all(a.graph_objects <= b.graph_objects for a, b in zip(near, full, strict=True))
    assert any(a.graph_objects < b.graph_objects for a, b in zip(near, full, strict=True))


def test_anchor_and_template_of_constraints():
    cs: list[dict[str, Any]] = [
        {"kind": "class", "classes": ["building"]},
        {"kind": "color", "color": "brown"},
        {"kind": "fronts", "road": "Portland Lane"},
        {"kind": "nth_from_corner", "road": "Portland Lane", "road2": "Calthorpe Place", "index": 6},
    ]
    assert anchor_of(cs) == "Portland Lane"
    assert template_of(ObjectClass.BUILDING, cs) == "building: fronts + nth_from_corner"
    cs = [{"kind": "on_road", "road": "Queens Way"}, {"kind": "side_of", "landmark": "Aldi", "direction": "east"}]
    assert anchor_of(cs) == "Aldi"  # a named place over the road, as the real CityNav labels have it


def test_the_cli_on_a_written_world(tiny, tmp_path, capsys):
    world = tmp_path / "world"
    write_dataset(tiny, world)
    out_json = tmp_path / "out.json"
    argv = ["bench", "localize", "--world", str(world), "--split", "val_seen", "--limit", "3", "--no-semantic"]
    code = main([*argv, "--json", str(out_json), "--failures", "3"])
    assert code == 0
    assert "| split |" in capsys.readouterr().out
    doc = json.loads(out_json.read_text())
    assert doc["summary"]["all"]["n"] == 3 and len(doc["rows"]) == 3 and doc["summary"]["split"] == "val_seen"
    res = run_localize(LocalizePlan(world=world, split=None, limit=2, semantic=False))
    assert len(res.rows) == 2 and res.summary["split"] == "all"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--world", "/nonexistent/world"], "is not a dataset directory"),
        (["--seed", "-1"], "--seed must be"),
        (["--seed", "3", "--blocks", "0"], "--blocks must be"),
        (["--seed", "3", "--radius", "-5"], "--radius must be"),
    ],
)
def test_bad_input_is_one_line_and_a_non_zero_exit(capsys, argv: list[str], message: str, tmp_path: Path):
    code = main(["bench", "localize", *argv])
    err = capsys.readouterr().err.strip()
    assert code == 1 and message in err and len(err.splitlines()) == 1
