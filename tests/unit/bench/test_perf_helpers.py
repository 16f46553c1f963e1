"""Small pieces of the speed report: episode picking, speed-ups, /proc readers, the floor's replay."""

from __future__ import annotations

import os

from services.bench import procstat, throughput
from services.bench.perf import pick


def test_pick_takes_difficulties_in_turn() -> None:
    order = {("s", "easy"): ["e0", "e1"], ("s", "medium"): ["m0"], ("s", "hard"): ["h0", "h1", "h2"]}
    assert pick(order, "s", 4) == ["e0", "m0", "h0", "e1"]
    assert pick(order, "s", 10) == ["e0", "m0", "h0", "e1", "h1", "h2"]
    assert pick(order, "s", 2, skip=1) == ["e1", "h1"]
    assert pick(order, "other", 3) == []


def test_speedup_compares_configs_of_one_run() -> None:
    results = [
        {"workers": 1, "concurrency": 8, "episodes_per_min": 10.0},
        {"workers": 2, "concurrency": 1, "episodes_per_min": 5.0},
        {"workers": 2, "concurrency": 8, "episodes_per_min": 15.0},
        {"workers": 4, "concurrency": 8, "episodes_per_min": 18.0},
    ]
    assert throughput.speedup(results, key="episodes_per_min", base={"workers": 1}, other={"workers": 4}) == 1.8
    assert (
        throughput.speedup(
            results,
            key="episodes_per_min",
            base={"workers": 2, "concurrency": 1},
            other={"workers": 2, "concurrency": 8},
        )
        == 3.0
    )
    assert throughput.speedup(results, key="episodes_per_min", base={"workers": 3}, other={"workers": 4}) is None
    assert throughput.Config(1, 8).name == "1 worker, 8 in parallel"


def test_proc_readers_see_this_process() -> None:
    me = {"me": os.getpid()}
    rss = procstat.snapshot_rss(me)
    assert rss["me"] > 10.0
    assert (procstat.cpu_s(os.getpid()) or 0.0) > 0.0
    assert procstat.rss_mib(2**22 + 12345) is None
    assert procstat.cpu_delta({"a": 1.0, "b": 2.0}, {"a": 1.5, "c": 3.0}) == {"a": 0.5}
    sampler = procstat.RssSampler(lambda: me, period_s=0.01).start()
    out = sampler.stop()
    assert out["me"]["samples"] >= 1 and out["me"]["peak_mib"] >= out["me"]["median_mib"]
