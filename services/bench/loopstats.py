"""Event-loop lag of the stack's services over one phase of ``geonav bench perf``.

Every service exports ``geonav_loop_lag_seconds`` (:mod:`shared.looplag`), a histogram since start;
the phase's own distribution is the difference of two scrapes, one before and one after. Quantiles
are read as the upper bound of the bucket they fall in (a p99 "≤ 2 ms" is honest about the bucket
width), the mean is exact.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import httpx
from prometheus_client.parser import text_string_to_metric_families

from shared.looplag import HISTOGRAM

SERVICES = ("simulator", "perception", "memory", "reasoner", "orchestrator")


@dataclass(frozen=True)
class LagHistogram:
    """One service's cumulative bucket counts (upper bound in seconds → count), sum and count."""

    buckets: dict[float, float]
    total_s: float
    count: float

    def minus(self, earlier: LagHistogram) -> LagHistogram:
        return LagHistogram(
            {le: n - earlier.buckets.get(le, 0.0) for le, n in self.buckets.items()},
            self.total_s - earlier.total_s,
            self.count - earlier.count,
        )

    def quantile(self, q: float) -> float | None:
        """The upper bound of the bucket holding the q-quantile (inf when past the last bound)."""
        if self.count <= 0:
            return None
        want = q * self.count
        for le in sorted(self.buckets):
            if self.buckets[le] >= want:
                return le
        return math.inf


def parse(text: str) -> LagHistogram | None:
    """The lag histogram of a Prometheus text exposition (None when the service exports none)."""
    buckets: dict[float, float] = {}
    total = count = None
    for family in text_string_to_metric_families(text):
        if family.name != HISTOGRAM:
            continue
        for s in family.samples:
            if s.name.endswith("_bucket"):
                buckets[float(s.labels["le"])] = s.value
            elif s.name.endswith("_sum"):
                total = s.value
            elif s.name.endswith("_count"):
                count = s.value
    if total is None or count is None:
        return None
    return LagHistogram(buckets, total, count)


def scrape(url_of: Callable[[str], str], services: Sequence[str] = SERVICES) -> dict[str, LagHistogram]:
    """Each service's histogram now (``/metrics`` needs no token); a service that fails is left out."""
    out: dict[str, LagHistogram] = {}
    for name in services:
        try:
            h = parse(httpx.get(f"{url_of(name)}/metrics", timeout=5.0).text)
        except httpx.HTTPError:
            continue
        if h is not None:
            out[name] = h
    return out


def _ms(v: float | None) -> float | None:
    return None if v is None or math.isinf(v) else round(v * 1e3, 3)


def over(before: Mapping[str, LagHistogram], after: Mapping[str, LagHistogram]) -> dict[str, dict[str, Any]]:
    """Per service, the phase's lag: samples, mean, p50 and p99 bucket bounds, share over 10 ms."""
    out: dict[str, dict[str, Any]] = {}
    for name, h in after.items():
        d = h.minus(before[name]) if name in before else h
        if d.count <= 0:
            continue
        under_10ms = max((n for le, n in d.buckets.items() if le <= 0.01), default=0.0)
        out[name] = {
            "samples": int(d.count),
            "mean_ms": round(d.total_s / d.count * 1e3, 3),
            "p50_le_ms": _ms(d.quantile(0.5)),
            "p99_le_ms": _ms(d.quantile(0.99)),
            "over_10ms": round(1.0 - under_10ms / d.count, 4),
        }
    return out


def text(perf: Mapping[str, Any]) -> str:
    """The §2 table: each service's loop lag at 1 episode in flight (§2.1) and at the most (§2.5)."""
    one = (perf.get("latency") or {}).get("loop_lag") or {}
    tp = [t for t in perf.get("throughput") or [] if t.get("loop_lag")]
    many = max(tp, key=lambda t: (t.get("concurrency", 0), -abs(t.get("workers", 0) - 2)), default=None)
    if not one and many is None:
        return "(not measured: the stack's services export no loop lag)"
    head = ["service", "1 in flight: mean / p50 / p99 (ms)", "> 10 ms"]
    if many is not None:
        head += [f"{many.get('concurrency')} in flight, {many.get('workers')} workers: mean / p50 / p99", "> 10 ms"]

    def cells(s: Mapping[str, Any] | None) -> list[str]:
        if not s:
            return ["–", "–"]
        p50 = "–" if s.get("p50_le_ms") is None else f"≤ {s['p50_le_ms']:g}"
        p99 = "> 2500" if s.get("p99_le_ms") is None else f"≤ {s['p99_le_ms']:g}"
        return [f"{s['mean_ms']:.2f} / {p50} / {p99}", f"{100 * s['over_10ms']:.1f} %"]

    rows = []
    for name in SERVICES:
        row = [name, *cells(one.get(name))]
        if many is not None:
            row += cells(many["loop_lag"].get(name))
        rows.append(row)
    lines = [
        "How late each service's event loop ran a callback that was due (`geonav_loop_lag_seconds` in "
        "`/metrics`, a 50 ms ticker; quantiles are bucket bounds), over §2.1's episodes and over the "
        "throughput run with the most episodes in flight.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
        *("| " + " | ".join(r) + " |" for r in rows),
    ]
    return "\n".join(lines)
