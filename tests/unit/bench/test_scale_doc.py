"""The scaling section: rendered from its results file alone, priced in the full plan, placed in the document."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from services.bench import document, scale_doc


def result(**handover: Any) -> dict[str, Any]:
    return {
        "quick": False,
        "machine": {"cpu": "Test CPU (2 cores)", "date": "2026-12-21 20:00 UTC"},
        "load_before": [3.0, 2.0, 1.0],
        "load_after": [4.0, 3.0, 2.0],
        "wall_s": 150.0,
        "settings": {
            "episodes": 12,
            "max_steps": 25,
            "parallel": 4,
            "workers": 2,
            "lease_s": 15.0,
            "claim_poll_s": 1.0,
        },
        "world": "seed 7, 2 blocks",
        "throughput": [
            {
                "config": "1 replica",
                "in_flight": 4,
                "episodes": 12,
                "finished": 12,
                "wall_s": 40.0,
                "episodes_per_min": 18.0,
            },
            {
                "config": "2 replicas",
                "in_flight": 8,
                "episodes": 12,
                "finished": 12,
                "wall_s": 22.0,
                "episodes_per_min": 32.7,
                "same_as_1_replica": 12,
            },
        ],
        "speedup_2_over_1": 1.82,
        "speedup_2_over_1_wide": 0.98,
        "handover": {
            "taken_over": 4,
            "episodes": 12,
            "finished": 12,
            "first_step_after_kill_s": [16.3, 16.4, 16.6, 19.8],
            "handover_s": 19.8,
            "all_done_after_kill_s": 24.0,
            "same_as_1_replica": 12,
            **handover,
        },
    }


def test_the_section_is_rendered_from_the_results_file(tmp_path: Path) -> None:
    assert scale_doc.section(tmp_path) == "(not measured yet: `geonav bench scale`)"
    path = scale_doc.save(tmp_path, result())
    assert path == tmp_path / "benchmarks" / "scale.json"
    text = scale_doc.section(tmp_path)
    assert "| 1 replica | 4 | 12/12 | 40.0 | 18.00 | – |" in text
    assert "| 2 replicas | 8 | 12/12 | 22.0 | 32.70 | 12/12 |" in text
    assert "**1.82×**" in text and "**0.98×**" in text
    assert "**19.8 s**" in text and "16.3, 16.4, 16.6, 19.8" in text
    assert "load average 3.0 / 2.0 / 1.0 before" in text and "Quick settings" not in text
    assert scale_doc.section(tmp_path) == text  # a pure function of the file


def test_a_taken_over_episode_that_did_not_step_is_named_not_timed(tmp_path: Path) -> None:
    scale_doc.save(tmp_path, result(handover_s=None, ended_without_a_step={"ep-1": "failed: memory timeout"}))
    text = scale_doc.section(tmp_path)
    assert "**– s**" in text and "- `ep-1`: failed: memory timeout" in text


def test_a_broken_file_reads_as_not_measured(tmp_path: Path) -> None:
    (tmp_path / "benchmarks").mkdir()
    (tmp_path / scale_doc.RESULTS).write_text("{not json")
    assert scale_doc.load(tmp_path) is None
    (tmp_path / scale_doc.RESULTS).write_text(json.dumps([1, 2]))
    assert scale_doc.section(tmp_path).startswith("(not measured yet")


def test_the_document_places_it_after_the_speed_report(tmp_path: Path) -> None:
    scale_doc.save(tmp_path, result())
    text = document.render({}, [], written=[], out_dir=tmp_path, docs_dir=tmp_path)
    speed, scaling, services = (text.index(h) for h in ("## 2. Speed", "## 2b. Orchestrator replicas", "## 3. "))
    assert speed < scaling < services and "**19.8 s**" in text


def test_the_full_plan_prices_it_as_an_optional_section(tmp_path: Path) -> None:
    from services.bench import fullplan
    from services.bench.navreport import QUICK

    world = tmp_path / "w"
    (world / "citynav").mkdir(parents=True)
    (world / "citynav" / "citynav_test_unseen_easy.json").write_text("[" + ",".join(["{}"] * 6) + "]")
    for quick in (True, False):
        secs = {s.name: s for s in fullplan.sections(QUICK, world, fullplan.QUICK_MATRIX, quick=quick)}
        scale = secs["scale"]
        assert not scale.required and scale.fixed_s == fullplan.SCALE_S["quick" if quick else "full"] > 0
    names = list(secs)
    assert names.index("scale") == names.index("pages") - 1  # after the tables, before the pages
