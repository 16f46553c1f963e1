"""The quick load test: 12 short episodes submitted at once to the e2e stack (2 perception workers).

Asserted: every episode finishes and no process of the stack logged an ERROR line or a traceback
(over the whole e2e session up to here). Measured and printed, never asserted: the status-read
latency under that load and the peak RSS per process (``geonav bench load`` is the full version).
"""

from __future__ import annotations

import asyncio
import json

import pytest

from services.bench.load import LoadPlan, log_errors, run_load
from services.cli.stack import HTTP_ORDER, read_pid

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def test_twelve_episodes_at_once_all_finish_with_clean_logs(stack):
    layout = stack.layout

    def pids() -> dict[str, int]:
        names = ["router", *HTTP_ORDER, *(f"worker-{w}" for w in layout.workers)]
        return {n: p for n in names if (p := read_pid(layout.run_dir, n)) is not None}

    plan = LoadPlan(episodes=12, max_steps=12, readers=2, difficulties=("easy", "medium"), timeout_s=600)
    result = asyncio.run(run_load(stack.url, plan, pids=pids, run_dir=layout.run_dir))
    print("\n" + json.dumps({k: result[k] for k in ("wall_s", "status_reads", "rss_peak_mib")}, indent=1))
    assert result["finished"] == result["episodes"] == 12, result["failed"]
    assert result["status_read_errors"] == 0
    assert len(result["rss_peak_mib"]) == len(HTTP_ORDER) + 1 + len(layout.workers)
    assert log_errors(layout.run_dir) == {}, result["log_error_samples"]
