"""A relation the parse found but the chain cannot express is in the parse result (``unused``), in
``geonav parse --json`` and in what the orchestrator traces (``parsed.json_dict()``), never dropped.

The sentences are written for this file.
"""

from __future__ import annotations

import json

import pytest
from pydantic import ValidationError

from services.cli.main import main
from services.reasoner.parsing import InstructionParser
from shared.schemas.instruction import ParsedInstruction, UnusedRelation
from shared.schemas.vocab import Relation

PARSER = InstructionParser()
NAMES = ["Hollybush Lane", "Fenwick Street", "Greggs"]
EDGE = "The grey van parked right at the edge of the map, near Greggs."


def test_unused_relations_reach_the_parse_result() -> None:
    d = PARSER.parse(EDGE, NAMES)
    kinds = {u.kind for u in d.parsed.unused}
    assert Relation.EDGE_OF_MAP in kinds
    assert [u.kind for u in d.parsed.unused] == [u.relation for u in d.unused]
    edge = next(u for u in d.parsed.unused if u.kind is Relation.EDGE_OF_MAP)
    assert edge.phrase == "edge of the map" and edge.reason


def test_the_trace_form_carries_them() -> None:
    dumped = PARSER.parse(EDGE, NAMES).parsed.json_dict()
    assert any(u["kind"] == "edge_of_map" for u in dumped["unused"])
    again = ParsedInstruction.model_validate(dumped)
    assert again.unused == PARSER.parse(EDGE, NAMES).parsed.unused


def test_a_fully_carried_parse_has_none() -> None:
    assert PARSER.parse("The red house next to Greggs.", NAMES).parsed.unused == []


def test_unused_is_validated() -> None:
    with pytest.raises(ValidationError):
        UnusedRelation(kind=Relation.CORNER, reason="")
    with pytest.raises(ValidationError):
        UnusedRelation(kind=Relation.CORNER, reason="x" * 201)
    with pytest.raises(ValidationError):
        UnusedRelation.model_validate({"kind": "corner", "reason": "r", "extra": 1})


def test_geonav_parse_prints_them(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["parse", EDGE, "--landmarks", ";".join(NAMES), "--json", "--no-semantic"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert any(u["kind"] == "edge_of_map" and u["reason"] for u in data["unused"])
    assert main(["parse", EDGE, "--landmarks", ";".join(NAMES), "--no-semantic"]) == 0
    assert 'unused:      edge_of_map "edge of the map"' in capsys.readouterr().out
