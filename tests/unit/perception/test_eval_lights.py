"""``geonav perception eval --light`` / ``--light-norm``: one row per light on the same frames, an A/B switch."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from services.cli import perception as cli
from services.perception.backends.exposure import LightParams
from services.perception.detector import create_detector
from services.perception.evaluation import TruthObject, evaluate
from services.perception.synthetic import make_frame
from services.perception.tools import sim_frames
from services.perception.tools.relight import parse_lights
from shared.errors import InvalidInput
from shared.settings import PerceptionWorkerSettings


class _Frame:
    def __init__(self, seed: int) -> None:
        s = make_frame(seed)
        self.frame, self.header = s.frame, s.header
        self.truth = [TruthObject(t.label, t.centroid, t.length_m, (), t.color) for t in s.truth]


@pytest.fixture(scope="module")
def detector():
    d = create_detector(PerceptionWorkerSettings())
    d.warmup()
    return d


def _args(**kw) -> argparse.Namespace:
    base = {"frames": 2, "altitude": 50.0, "image_size": 512, "batch": 1, "backend": "classical", "light_norm": "on"}
    return argparse.Namespace(**{**base, **kw})


def test_one_row_per_light_on_the_same_frames(detector, monkeypatch):
    rendered: list[int] = []

    def frames(world, **kw):
        rendered.append(1)
        return (_Frame(seed) for seed in range(kw["frames"]))

    monkeypatch.setattr(sim_frames, "eval_frames", frames)
    rows = cli._one_world(_args(), Path("w"), None, detector, [], parse_lights("none,exposure-0.5"))
    assert rendered == [1]  # rendered once for both lights
    assert [r["light"] for r in rows] == ["none", "exposure-0.5"]
    plain = evaluate(((f.frame, f.header, f.truth) for f in frames(None, frames=2)), detector).summary()
    assert rows[0]["classes"] == plain["classes"]  # the identity light is the plain evaluation
    table = cli._style_table({"seed": 3, "family": "grid", "backend": "classical", "styles": rows})
    assert "exposure-0.5" in table and "none" in table


def test_light_norm_switches_the_classical_normalisation(detector):
    cli._set_light_norm(detector, False)
    try:
        assert detector.light == LightParams(enabled=False)
    finally:
        cli._set_light_norm(detector, True)
    assert detector.light.enabled


def test_light_norm_off_on_a_backend_without_one_is_refused():
    class Other:
        pass

    cli._set_light_norm(Other(), True)  # nothing to switch on: no error
    with pytest.raises(InvalidInput, match="no light normalisation"):
        cli._set_light_norm(Other(), False)
