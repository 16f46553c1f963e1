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
