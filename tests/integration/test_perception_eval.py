"""``geonav perception eval`` on a small generated world (the simulator's generator and renderer)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.support.procs import REPO

pytestmark = [pytest.mark.integration]


def _geonav(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "services.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "world"
    proc = _geonav("world", "generate", "--seed", "3", "--out", str(out), "--blocks", "1", "--size-m", "200")
    assert proc.returncode == 0, proc.stderr
    return out


def test_eval_reports_every_class_as_json(world):
    proc = _geonav("perception", "eval", "--world", str(world), "--frames", "4", "--json")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["frames"] == 4 and report["frames_per_s"] > 0 and report["backend"] == "classical"
    car = report["classes"]["car"]
    assert set(car) >= {"precision", "recall", "color_accuracy", "median_error_m", "p90_error_m"}
    assert car["tp"] > 0


def test_eval_prints_a_table(world):
    proc = _geonav("perception", "eval", "--world", str(world), "--frames", "2", "--split", "val_seen")
    assert proc.returncode == 0, proc.stderr
    assert "precision" in proc.stdout and "car" in proc.stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--world", "/nonexistent"), "is not a directory"),
        (("--frames", "0"), "--frames"),
        (("--split", "nope"), "unknown split"),
        (("--backend", "nope"), "unknown detector backend"),
        (("--altitude", "1"), "--altitude"),
    ],
)
def test_bad_input_is_one_line_and_exit_1(world, args, words):
    base = ["perception", "eval", "--world", str(world)]
    proc = _geonav(*base, *args)
    assert proc.returncode == 1
    assert words in proc.stderr and "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_eval_reports_colour_top3_and_cpu_frames_per_s(world):
    proc = _geonav("perception", "eval", "--world", str(world), "--frames", "2", "--json")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["frames_per_s_cpu"] > 0
    for s in report["classes"].values():
        if s["color_accuracy"] is not None:
            assert s["color_top3"] >= s["color_accuracy"]  # the top-1 name is in the top 3


def test_per_style_report_marks_the_held_out_style(world, tmp_path):
    # The same (classic) world read twice under two style names: the rows and the held-out mark are
    # what is checked, not any number on a held-out rendering (none is rendered here).
    from services.simulator.synth.combos import HELD_OUT

    out = tmp_path / "styles.json"
    styles = f"classic,{HELD_OUT.style}"
    proc = _geonav(
        "perception", "eval", "--styles", styles, "--world", str(world), "--world", str(world),
        "--frames", "2", "--json", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert [r["style"] for r in report["styles"]] == ["classic", HELD_OUT.style]
    assert [r["held_out"] for r in report["styles"]] == [False, True]
    assert f"{HELD_OUT.style} (held-out)" in proc.stdout and "car P" in proc.stdout
    assert report["styles"][0]["classes"] == report["styles"][1]["classes"]  # same world, same numbers


def test_per_style_report_generates_worlds_from_a_seed(tmp_path):
    out = tmp_path / "styles.json"
    proc = _geonav(
        "perception", "eval", "--styles", "classic", "--seed", "3", "--blocks", "1", "--size-m", "200",
        "--frames", "2", "--work", str(tmp_path / "worlds"), "--json", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())["styles"]
    assert len(rows) == 1 and rows[0]["held_out"] is False and rows[0]["frames"] == 2
    assert (tmp_path / "worlds").is_dir()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--styles", "classic,nope", "--seed", "3"), "unknown style"),
        (("--styles", "classic"), "needs --seed"),
    ],
)
def test_bad_style_input_is_one_line_and_exit_1(args, words):
    proc = _geonav("perception", "eval", *args)
    assert proc.returncode == 1
    assert words in proc.stderr and "Traceback" not in proc.stderr
