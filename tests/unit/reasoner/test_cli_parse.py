"""``geonav parse``: text and JSON output, one-line errors with a non-zero exit."""

from __future__ import annotations

import json

import pytest

from services.cli.main import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["parse", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_output_is_the_parsed_instruction(capsys):
    code, out, _ = run(
        capsys,
        "The black car between a red car and a white car behind the national probation service",
        "--landmarks",
        "National Probation Service;One Stop",
        "--json",
        "--no-semantic",
    )
    assert code == 0
    data = json.loads(out)
    assert data["target"]["class"] == "car" and data["target"]["colors"] == ["black"]
    assert (
        data["landmarks"] == ["National Probation Service"] and data["op_chain"][0]["method"] == "get_geonode_by_name"
    )


def test_text_output(capsys):
    code, out, _ = run(capsys, "a white van near One-Stop", "--landmarks", "One Stop", "--no-semantic")
    assert code == 0 and "target:      van_truck" in out and "op chain:" in out


@pytest.mark.parametrize("text", ["", "x" * 2001])
def test_bad_input_is_one_line_and_exit_1(capsys, text):
    code, out, err = run(capsys, text, "--no-semantic")
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("geonav parse: error: bad input: instruction")


def test_bad_landmark_is_rejected(capsys):
    code, _, err = run(capsys, "the car", "--landmarks", "x" * 201, "--no-semantic")
    assert code == 1 and "landmarks" in err


def test_unreachable_reasoner_is_one_line(capsys):
    code, _, err = run(capsys, "the car", "--url", "http://127.0.0.1:9", "--no-semantic")
    assert code == 1 and err.startswith("geonav parse: error:") and err.count("\n") == 1
