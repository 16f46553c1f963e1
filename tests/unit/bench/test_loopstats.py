"""Loop lag over a phase: the difference of two scrapes, quantiles as bucket bounds, the §2 table."""

from __future__ import annotations

import math

from prometheus_client import CollectorRegistry, generate_latest

from services.bench import loopstats
from shared.looplag import LoopLagMonitor


def exposition(lags: list[float]) -> str:
    registry = CollectorRegistry()
    monitor = LoopLagMonitor(registry)
    for lag in lags:
        monitor.observe(lag)
    return generate_latest(registry).decode()


def test_a_phase_is_the_difference_of_two_scrapes() -> None:
    before = loopstats.parse(exposition([0.3] * 10))
    after = loopstats.parse(exposition([0.3] * 10 + [0.0004] * 98 + [0.004, 0.04]))
    assert before is not None and after is not None
    phase = loopstats.over({"memory": before}, {"memory": after})["memory"]
    assert phase["samples"] == 100
    assert phase["p50_le_ms"] == 0.5 and phase["p99_le_ms"] == 5.0
    assert phase["over_10ms"] == 0.01
    assert math.isclose(phase["mean_ms"], (98 * 0.4 + 4 + 40) / 100, rel_tol=1e-3)


def test_a_lag_past_every_bucket_and_a_service_without_the_metric() -> None:
    h = loopstats.parse(exposition([5.0]))
    assert h is not None and h.quantile(0.99) == math.inf
    assert loopstats.over({}, {"reasoner": h})["reasoner"]["p99_le_ms"] is None
    assert loopstats.parse("# nothing here\n") is None


def test_the_table_names_both_loads() -> None:
    one = loopstats.over({}, {"memory": loopstats.parse(exposition([0.001] * 10))})  # type: ignore[dict-item]
    many = loopstats.over({}, {"memory": loopstats.parse(exposition([0.03] * 10))})  # type: ignore[dict-item]
    perf = {
        "latency": {"loop_lag": one},
        "throughput": [
            {"workers": 2, "concurrency": 1, "loop_lag": one},
            {"workers": 2, "concurrency": 8, "loop_lag": many},
        ],
    }
    text = loopstats.text(perf)
    assert "8 in flight, 2 workers" in text
    memory = next(line for line in text.splitlines() if line.startswith("| memory"))
    assert "≤ 1 " in memory and "≤ 50" in memory and "100.0 %" in memory
    assert loopstats.text({}).startswith("(not measured")
