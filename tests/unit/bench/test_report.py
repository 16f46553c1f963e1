"""The document and its files: rebuilt from saved results, one half kept when the other is re-run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from services.bench import document, report
from services.bench.tables import cell_id


def ms(median: float) -> dict[str, float]:
    return {"median_ms": median, "p99_ms": 2 * median, "n": 10}


def fake_perf() -> dict[str, Any]:
    comps = {c: ms(v) for c, v in {"sim": 2, "transport": 5, "perception": 40, "memory": 10, "decision": 1}.items()}
    comps |= {"orchestration": ms(0.5), "frame_hop": ms(1), "critical_path": ms(57.5), "step_total": ms(58.5)}
    size = {
        "target_nodes": 10_000,
        "object_nodes": 10_080,
        "edges": 137_000,
        "build_s": 5.0,
        **{k: ms(v) for k, v in {"merge": 0.05, "merge_naive": 2, "insert": 0.3, "insert_naive": 4}.items()},
        "chain4": ms(0.4),
        "chain4_naive": ms(260),
        "merge_ratio": 40.0,
        "insert_ratio": 13.3,
        "chain4_ratio": 650.0,
        "samples": {"merge_detections": 480, "insert_detections": 360, "naive_detections": 20},
    }
    tp = [
        {"config": f"{w} workers, 8 in parallel", "workers": w, "concurrency": 8, "episodes": 8, "finished": 8}
        | {"steps": 600, "wall_s": 60.0 / w, "episodes_per_min": 8.0 * w, "steps_per_s": 10.0 * w, "cores": 1.5}
        | {"cpu_s_by_service": {"memory": 5.0}}
        for w in (1, 4)
    ]
    return {
        "machine": {"cpu": "Test CPU (2 cores)", "memory": "8 GiB", "gpu": "no GPU", "python": "3.11", "os": "Linux"}
        | {"date": "2026-01-01 00:00 UTC"},
        "stack": {"workers": 2},
        "latency": {"components": comps, "calls": {"reasoner decide": ms(30)}, "episodes": 2, "steps": 20},
        "floor": {"render": ms(1), "detect": ms(30), "memory": ms(5), "step": ms(36), "steps": 20},
        "floor_ratio": 1.6,
        "transport": {"payload_bytes": 786432, "zenoh_round_trip": ms(1.2), "http_round_trip": ms(3.6)}
        | {"ratio_zenoh_over_http_median": 0.333},
        "hsg": {"sizes": [size]},
        "throughput": tp,
        "speedups": {"workers_1_to_2": None, "workers_1_to_4": 4.0, "in_flight_1_to_n": 2.0},
        "rss": {"idle": {"router": 60.0, "worker-w0": 100.0}, "load": {"router": {"peak_mib": 90, "median_mib": 80}}},
        "phases_s": {"total": 400.0},
    }


def fake_nav() -> dict[str, Any]:
    rows = []
    for agent, sr in (("random", False), ("greedy", False), ("geonav", True)):
        for rep in range(2):
            rows.append(
                {
                    "cells": [cell_id("t1", "test_unseen", agent)],
                    "label": agent,
                    "repeat": rep,
                    "dataset_episode": "m:1:0",
                    "difficulty": "easy",
                    "status": "finished",
                    "metrics": {"ne": 5.0, "success": sr, "oracle_success": sr, "spl": 0.5 if sr else 0.0},
                    "stage_ends": {"start": 90.0, "navigate": 40.0, "search": 30.0, "localize": 5.0}
                    if agent == "geonav"
                    else None,
                }
            )
    return {
        "world": {"seed": 11, "blocks": 12, "path": "w"},
        "world_episodes": {"test_unseen/easy": 50},
        "stack": {"workers": 2, "parallel": 8},
        "sizes": {"deterministic_repeats": 2},
        "max_steps": 200,
        "budget_s": 100.0,
        "runs": 6,
        "estimate_s": 90.0,
        "wall_s": 80.0,
        "episodes_per_min": 4.5,
        "steps_per_s": 9.0,
        "cancelled": 0,
        "llm": False,
        "total_wall_s": 120.0,
        "rows": rows,
    }


def test_render_has_headline_tables_and_speed_sections(tmp_path: Path) -> None:
    nav = fake_nav()
    rows = nav.pop("rows")
    payload = {"meta": {"quick": False}, "perf": fake_perf(), "nav": nav}
    text = document.render(payload, rows, written=["bench_latency.png"], out_dir=tmp_path, docs_dir=tmp_path)
    assert text == document.render(payload, rows, written=["bench_latency.png"], out_dir=tmp_path, docs_dir=tmp_path)
    head = text.split("## 1.")[0]
    assert "SR on test_unseen, geonav | 100.0 % [" in head
    assert "58.5 ms median" in head and "| 0.33 |" in head
    assert "4-op chain 650.0×" in head and "| 4.00× |" in head
    for section in ("### Table 1", "### Table 2", "### Table 3", "### Table 5", "### Goal progress", "### 2.6"):
        assert section in text
    assert "was **not run**" in text  # no LLM endpoint
    assert "![latency breakdown](img/bench_latency.png)" in text
    assert "bench_goal_progress.png" not in text  # not written: not linked


def test_render_without_results_says_so(tmp_path: Path) -> None:
    text = document.render({"meta": {"quick": True}}, [], written=[], out_dir=tmp_path, docs_dir=tmp_path)
    assert "Quick run" in text and "no results yet" in text
    assert "has not been run yet: `geonav bench report`" in text


def test_per_service_files_are_linked_with_their_command(tmp_path: Path) -> None:
    from services.bench import pages

    (tmp_path / "benchmarks").mkdir()
    (tmp_path / "benchmarks" / "tool.md").write_text("# Tool\n\n    .venv/bin/python -m services.tool.bench --quick\n")
    (tmp_path / "benchmarks" / "memory.md").write_text("# Memory\n\nMeasured by `something else`\n")
    out = tmp_path / "quick"
    out.mkdir()
    text = document.services_section(tmp_path, out)
    assert "[Tool](../benchmarks/tool.md) — `.venv/bin/python -m services.tool.bench --quick`" in text
    memory = next(p for p in pages.PAGES if p.name == "memory")
    assert f"[Memory](../benchmarks/memory.md) — `{memory.command}`" in text  # a generated page: its command


def test_write_keeps_the_other_half(tmp_path: Path) -> None:
    report.write(tmp_path, {"perf": fake_perf(), "nav": fake_nav()}, quick=False)
    saved = json.loads((tmp_path / report.RESULTS).read_text())
    assert saved["nav"]["runs"] == 6 and "rows" not in saved["nav"]
    assert len((tmp_path / report.EPISODES).read_text().splitlines()) == 6
    assert {p.name for p in (tmp_path / "img").iterdir()} == {
        "bench_goal_progress.png",
        "bench_latency.png",
        "bench_hsg_scaling.png",
        "bench_throughput.png",
    }
    first = (tmp_path / "benchmarks.md").read_text()
    perf = fake_perf()
    perf["transport"]["ratio_zenoh_over_http_median"] = 0.5
    report.write(tmp_path, {"perf": perf}, quick=False)  # `bench perf` alone
    second = (tmp_path / "benchmarks.md").read_text()
    assert "| 0.50 |" in second and "SR on test_unseen, geonav | 100.0 % [" in second
    assert first.split("## 1.")[1].split("## 2.")[0] == second.split("## 1.")[1].split("## 2.")[0]


def test_large_jsonl_goes_under_geonav(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(report, "MAX_JSONL_BYTES", 10)
    monkeypatch.setattr(report, "EPISODES_FALLBACK", tmp_path / "fallback" / "nav.jsonl")
    report.write(tmp_path / "docs", {"nav": fake_nav()}, quick=False)
    saved = json.loads((tmp_path / "docs" / report.RESULTS).read_text())
    assert saved["nav"]["episodes_file"] == str(tmp_path / "fallback" / "nav.jsonl")
    assert not (tmp_path / "docs" / report.EPISODES).exists()
    text = (tmp_path / "docs" / "benchmarks.md").read_text()
    assert "fallback/nav.jsonl" in text


def test_cli_rejects_bad_budgets_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from services.cli.main import main

    assert main(["bench", "report", "--budget-s", "1", "--out", "/nonexistent"]) == 1
    assert "--budget-s must be between" in capsys.readouterr().err
    assert main(["bench", "perf", "--parallel", "65"]) == 1
    assert "--parallel must be between 0 (from the machine) and 64" in capsys.readouterr().err


def test_quick_output_goes_under_geonav() -> None:
    import argparse

    assert report.out_dir(argparse.Namespace(out=None, quick=True)) == report.QUICK_OUT
    assert report.out_dir(argparse.Namespace(out=None, quick=False)) == Path("docs")
    assert report.out_dir(argparse.Namespace(out="x", quick=True)) == Path("x")
