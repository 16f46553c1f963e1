"""``geonav bench language``: the hand-label file, the kind → chain-operation mapping, the scorer.

The real texts stay in ``../shared/realdata``; only the CLI test needs them (skipped without them).
"""

from __future__ import annotations

import json
from typing import Any

import pytest

from services.bench.language import (
    LABELS,
    OP_KINDS,
    REAL_TEXTS,
    Expressed,
    LabelSet,
    RelationKind,
    RelationLabel,
    TextLabel,
    carried,
    expressed,
    label_statistics,
    load_labels,
    load_texts,
    present,
    score_text,
    summarise,
)
from services.cli.main import main
from services.reasoner.parsing import ParseDetail
from shared.schemas.instruction import ParsedInstruction, TargetSpec
from shared.schemas.query import Operation, OpMethod
from shared.schemas.vocab import Color, ObjectClass

K = RelationKind


def op(method: str, *args: Any, **kwargs: Any) -> Operation:
    return Operation(method=OpMethod(method), args=list(args), kwargs=kwargs)


def rel(kind: K, **kw: Any) -> RelationLabel:
    return RelationLabel.model_validate({"kind": kind, **kw})


# --- the label file ---------------------------------------------------------------------------------


def test_the_label_file_validates_and_covers_every_real_text():
    labels = load_labels()
    assert len(labels.labels) == 256
    assert all(key.startswith("birmingham_block_5:") for key in labels.labels)
    stats = label_statistics(labels)
    assert stats["ordinal"]["texts"] >= 40 and stats["across_from"]["texts"] >= 20
    if REAL_TEXTS.exists():
        assert set(load_texts()) == set(labels.labels)


def test_the_label_file_holds_labels_only():
    doc = json.loads(LABELS.read_text())
    allowed = {"target_class", "colors", "roof_colors", "landmarks", "relations"}
    for lab in doc["labels"].values():
        assert set(lab) <= allowed
        for r in lab["relations"]:
            assert set(r) <= {"kind", "anchor", "other", "ref", "side", "index", "from", "frame"}
            assert len(r.get("ref") or "") <= 60  # a name for the relatum, not a quotation


def test_the_schema_refuses_what_a_label_cannot_mean():
    with pytest.raises(ValueError, match="index"):
        rel(K.ORDINAL)
    with pytest.raises(ValueError, match="side"):
        rel(K.SIDE_OF, anchor="A")
    with pytest.raises(ValueError, match="frame"):
        rel(K.SIDE_OF, anchor="A", side="left")
    doc = {
        "about": "",
        "landmark_names": ["A"],
        "roads": [],
        "labels": {"m:1:1": {"target_class": "car", "landmarks": [], "relations": [{"kind": "behind", "anchor": "A"}]}},
    }
    with pytest.raises(ValueError, match="does not mention"):
        LabelSet.model_validate(doc)
    doc["labels"]["m:1:1"]["relations"][0]["anchor"] = "B"
    with pytest.raises(ValueError, match="unknown landmark"):
        LabelSet.model_validate(doc)


# --- kind → operations ------------------------------------------------------------------------------


def test_every_mapped_kind_is_a_relation_kind_and_the_table_is_the_only_mapping():
    assert all(kinds and kinds <= set(RelationKind) for kinds in OP_KINDS.values())
    mapped = set().union(*OP_KINDS.values())
    assert K.SIDE_OF_ROAD not in mapped  # only about a road: see the road-side test
    assert K.EDGE_OF_MAP not in mapped  # documented as unexpressed


def test_a_compass_side_of_a_road_is_side_of_road_and_of_a_place_is_not():
    chain = [
        op("get_geonode_by_name", "Walsall Road"),
        op("filter_by_relation", relation="south_of", landmark="Walsall Road"),
        op("filter_by_relation", relation="north_of", landmark="BMTR"),
        op("select_ordinal", position=2, from_landmark="BMTR", along="Regina Drive", travel_side="left"),
    ]
    facts = expressed(chain, roads=["Walsall Road", "Regina Drive"])
    assert carried(rel(K.SIDE_OF_ROAD, anchor="Walsall Road", side="south", frame="allocentric"), facts)
    # the traveller's hand along a road: ``along`` is a road by the operation's own contract
    assert carried(rel(K.SIDE_OF_ROAD, anchor="Regina Drive", side="left", frame="egocentric"), facts)
    assert not carried(rel(K.SIDE_OF_ROAD, anchor="BMTR", side="north", frame="allocentric"), facts)
    unknown = {f.anchor for f in expressed(chain) if f.kind is K.SIDE_OF_ROAD}
    assert unknown == {"Regina Drive"}  # roads unknown: a compass side is never claimed as a road's


def test_landmark_filters_express_their_kind_about_their_landmark():
    chain = [
        op("get_geonode_by_name", "Walsall Road"),
        op("get_child_nodes", relation_type=["adjacent_to", "contains"]),
        op("filter_by_class", "building"),
        op("filter_by_relation", relation="across_from", landmark="One Stop"),
        op("filter_by_relation", relation="behind", landmark="NCF"),
        op("filter_by_relation", relation="north_of", landmark="BMTR"),
        op("nearest_to", "Walsall Road"),
    ]
    facts = expressed(chain)
    assert Expressed(K.ON_ROAD, "Walsall Road") in facts
    assert Expressed(K.ACROSS_FROM, "One Stop") in facts
    assert Expressed(K.BEHIND, "NCF") in facts
    assert Expressed(K.SIDE_OF, "BMTR") in facts
    assert carried(rel(K.ACROSS_FROM, anchor="One Stop"), facts)
    assert not carried(rel(K.ACROSS_FROM, anchor="BMTR"), facts)
    assert present(rel(K.ACROSS_FROM, anchor="BMTR"), facts)  # the kind, with another anchor
    assert not present(rel(K.IN_FRONT_OF, anchor="NCF"), facts)


def test_children_steps_lot_chains_ordinals_corners_and_neighbours():
    lot = [
        op("get_geonode_by_name", "McDonald's"),
        op("get_child_nodes", relation_type=["contains", "adjacent_to"], include_self=True),
        op("filter_by_class", "parking_lot"),
        op("nearest_to", "McDonald's"),
        op("get_child_nodes", relation_type=["contains"]),
        op("filter_by_class", "car"),
        op("filter_by_relation", relation="between", object_class="car", color="red", other_color="white"),
        op("nearest_to", "McDonald's"),
    ]
    facts = expressed(lot)
    assert Expressed(K.IN_LOT, "McDonald's") in facts and Expressed(K.BETWEEN, None) in facts
    assert carried(rel(K.BETWEEN, ref="car:red car:white"), facts)
    across = [op("get_geonode_by_name", "One Stop"), op("get_child_nodes", relation_type=["across_from"])]
    assert Expressed(K.ACROSS_FROM, "One Stop") in expressed(across)
    counted = [
        op("get_geonode_by_name", "Teddington Grove"),
        op("get_child_nodes", relation_type=["adjacent_to", "contains"]),
        op("filter_by_class", "building"),
        op("select_ordinal", position=3, from_landmark="Cliveden Avenue", along="Teddington Grove"),
        op("nearest_to", "Teddington Grove", other="Cliveden Avenue"),
    ]
    facts = expressed(counted)
    assert carried(rel(K.ORDINAL, anchor="Teddington Grove", index=3, **{"from": "Cliveden Avenue"}), facts)
    assert not carried(rel(K.ORDINAL, anchor="Teddington Grove", index=3, **{"from": "Alexander Gardens"}), facts)
    assert carried(rel(K.CORNER, anchor="Cliveden Avenue"), facts)
    assert not carried(rel(K.END_OF, anchor="Teddington Grove"), facts)  # the 3rd is no end
    drive = [op("filter_by_class", "car"), op("filter_by_relation", relation="adjacent_to", object_class="building")]
    assert {f.kind for f in expressed(drive)} == {K.IN_DRIVEWAY, K.NEXT_TO}


def test_an_unnamed_relatum_is_not_carried_by_a_landmark_step():
    chain = [op("get_geonode_by_name", "Johnsons Apparel Master"), op("get_child_nodes")]
    facts = expressed(chain)
    assert carried(rel(K.NEAR, anchor="Johnsons Apparel Master"), facts)
    assert not carried(rel(K.NEAR, ref="track"), facts)
    assert present(rel(K.NEAR, ref="track"), facts)


# --- the scorer on hand-made parses -----------------------------------------------------------------


def detail(cls: ObjectClass, colours: list[Color], landmarks: list[str], chain: list[Operation]) -> ParseDetail:
    parsed = ParsedInstruction(
        target=TargetSpec.model_validate({"class": cls, "colors": colours}),
        landmarks=landmarks,
        primary_landmark=landmarks[0] if landmarks else None,
        op_chain=chain,
    )
    return ParseDetail(parsed, True, (), None, None, (), None, "")


def test_the_scorer_counts_class_colour_landmarks_and_relations():
    label = TextLabel(
        target_class=ObjectClass.BUILDING,
        colors=[Color.WHITE],
        landmarks=["National Probation Service"],
        relations=[rel(K.ACROSS_FROM, anchor="National Probation Service"), rel(K.EDGE_OF_MAP)],
    )
    good = [
        op("get_geonode_by_name", "National Probation Service"),
        op("get_child_nodes", relation_type=["across_from"]),
        op("filter_by_class", "building"),
        op("nearest_to", "National Probation Service"),
    ]
    a = score_text("m:1:1", label, detail(ObjectClass.BUILDING, [Color.WHITE], ["National Probation Service"], good))
    assert a.class_ok and a.colours_ok and a.roof_ok and a.landmarks_ok
    assert [r["carried"] for r in a.relations] == [True, False]
    bad = [op("filter_by_class", "car"), op("nearest_to", "uav")]
    b = score_text("m:1:2", label, detail(ObjectClass.CAR, [], ["One Stop"], bad))
    assert not (b.class_ok or b.colours_ok or b.landmarks_ok)
    assert (b.landmark_tp, b.landmark_fn, b.landmark_fp) == (0, 1, 1)
    s = summarise([a, b])
    assert s["texts"] == 2 and s["relations"] == 4
    assert s["by_kind"]["across_from"] == {"texts": 2, "relations": 2, "carried": 0.5, "present": 0.5}
    assert s["by_kind"]["edge_of_map"]["carried"] == 0.0
    assert s["target_class"] == 0.5 and s["landmark_recall"] == 0.5 and s["landmark_spurious"] == 0.5
    assert s["texts_all_carried"] == 0.0


def test_the_cli_skips_in_one_line_without_the_real_texts(tmp_path, capsys, monkeypatch):
    from services.bench import language

    monkeypatch.setattr(language, "REAL_TEXTS", tmp_path / "absent.jsonl")
    assert main(["bench", "language"]) == 0
    out = capsys.readouterr().out.strip()
    assert out.count("\n") == 0 and "skipped" in out


def test_the_cli_refuses_a_texts_path_it_cannot_read_in_one_line(tmp_path, capsys):
    assert main(["bench", "language", "--texts", str(tmp_path / "absent.jsonl")]) == 2
    bad = tmp_path / "bad.jsonl"
    bad.write_text("{not json\n")
    assert main(["bench", "language", "--texts", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no descriptions file" in err[0] and "cannot be read" in err[1]


def test_a_count_is_about_the_line_its_candidates_front():
    chain = [
        op("get_geonode_by_name", "NCF Distribution"),
        op("get_child_nodes", relation_type=["adjacent_to"]),
        op("filter_by_relation", relation="fronts", landmark="Walsall Road"),
        op("select_ordinal", 1, "right", "object"),
    ]
    assert carried(rel(K.ORDINAL, anchor="Walsall Road", index=1), expressed(chain))
    unfronted = [c for c in chain if c.method != "filter_by_relation"]
    assert not carried(rel(K.ORDINAL, anchor="Walsall Road", index=1), expressed(unfronted))
