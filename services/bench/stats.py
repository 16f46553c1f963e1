"""Small statistics helpers for benchmark reports."""

from __future__ import annotations

import statistics
from collections.abc import Sequence


def pct(values: Sequence[float], q: float) -> float:
    """The q-th percentile (0..100), nearest-rank."""
    if not values:
        return float("nan")
    s = sorted(values)
    k = max(0, min(len(s) - 1, round(q / 100 * (len(s) - 1))))
    return s[k]


def summary_ms(values_s: Sequence[float]) -> dict[str, float]:
    """Median and p99 in milliseconds."""
    return {
        "median_ms": round(statistics.median(values_s) * 1000, 3) if values_s else float("nan"),
        "p99_ms": round(pct(values_s, 99) * 1000, 3),
        "n": len(values_s),
    }


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    if not values:
        return float("nan"), float("nan")
    if len(values) == 1:
        return values[0], 0.0
    return statistics.fmean(values), statistics.stdev(values)
