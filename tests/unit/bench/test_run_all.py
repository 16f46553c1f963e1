"""``geonav bench all``: a section that fails is recorded and the others' results are written."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from services.bench import planner, report


def test_a_failed_section_is_reported_and_the_others_are_kept(tmp_path: Path, monkeypatch):
    machine = planner.Machine(1.0, 2)
    sections = [planner.Section("perf", "speed", True, fixed_s=1.0), planner.Section("t1_test", "t1", True)]
    schedule = planner.schedule(sections, 10.0, machine)
    monkeypatch.setattr(report, "plan", lambda args: (schedule, sections))

    def perf(args: argparse.Namespace, machine: planner.Machine) -> dict[str, object]:
        raise TimeoutError("no echo")

    nav = {"runs": 0, "rows": [], "world": {"seed": 5, "blocks": 2}}
    monkeypatch.setattr(report, "perf", perf)
    monkeypatch.setattr(report, "navigation", lambda args, s: nav)
    args = argparse.Namespace(out=tmp_path, quick=True)
    path, failed = report.run_all(args)
    assert failed == {"perf": "TimeoutError: no echo"}
    saved = json.loads((tmp_path / report.RESULTS).read_text())
    assert saved["failed"] == failed and saved["nav"]["runs"] == 0 and saved["perf"] is None
    assert "**Failed**" in path.read_text() and "`perf`: TimeoutError: no echo" in path.read_text()
