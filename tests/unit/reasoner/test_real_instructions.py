"""Parser accuracy on real CityNav descriptions (hand-labelled) and on a held-out set of our own.

The real texts stay in ``../shared/realdata`` (not redistributable); the fixture holds only labels
keyed by episode id. The targets are those of the reasoner issue: target class ≥ 95 %, landmark
recall ≥ 90 % with ≤ 5 % spurious landmarks, target colours exactly right ≥ 90 %.
"""

from __future__ import annotations

import json

import pytest

from services.reasoner.evaluation import REAL_LABELS, REAL_TEXTS, score_heldout, score_real
from services.reasoner.parsing import InstructionParser


@pytest.mark.skipif(not REAL_TEXTS.exists(), reason=f"real CityNav descriptions not available at {REAL_TEXTS}")
def test_accuracy_on_real_citynav_descriptions():
    s = score_real(InstructionParser())
    assert s is not None
    f = s.figures()
    print("real CityNav:", f)
    assert f["n"] >= 80
    assert f["target_class"] >= 0.95
    assert f["landmark_recall"] >= 0.90
    assert f["landmark_spurious"] <= 0.05
    assert f["target_colours_exact"] >= 0.90


def test_labels_are_keyed_by_episode_id_only():
    labels = json.loads(REAL_LABELS.read_text())["labels"]
    assert len(labels) >= 80
    for key, lab in labels.items():
        assert key.count(":") == 2
        assert set(lab) == {"class", "colors", "landmarks", "primary"}


def test_accuracy_on_held_out_descriptions():
    f = score_heldout(InstructionParser()).figures()
    print("held-out:", f)
    assert f["target_class"] >= 0.9 and f["target_colours_exact"] >= 0.85
    assert f["landmark_recall"] >= 0.85 and f["landmark_spurious"] <= 0.05
