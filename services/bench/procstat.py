"""Resident memory and CPU time of processes, from /proc (Linux), and a sampler for load windows."""

from __future__ import annotations

import os
import statistics
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def rss_mib(pid: int) -> float | None:
    """Resident set size (VmRSS) in MiB; None when the process is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds the process has used so far."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _TICK  # utime, stime (fields 14, 15 of stat)
    except (OSError, ValueError, IndexError):
        return None


def snapshot_rss(pids: Mapping[str, int]) -> dict[str, float]:
    return {name: round(v, 1) for name, pid in pids.items() if (v := rss_mib(pid)) is not None}


def cpu_times(pids: Mapping[str, int]) -> dict[str, float]:
    return {name: v for name, pid in pids.items() if (v := cpu_s(pid)) is not None}


def cpu_delta(before: Mapping[str, float], after: Mapping[str, float]) -> dict[str, float]:
    return {k: round(after[k] - before[k], 3) for k in after if k in before}


@dataclass
class RssSampler:
    """Samples the RSS of every process every ``period_s`` in a thread, between start() and stop().

    ``pids`` is asked again at every sample, so processes started meanwhile (a scaled-up worker) count.
    """

    pids: Callable[[], Mapping[str, int]]
    period_s: float = 0.5
    samples: dict[str, list[float]] = field(default_factory=dict)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def start(self) -> RssSampler:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="rss-sampler", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.is_set():
            for name, value in snapshot_rss(self.pids()).items():
                self.samples.setdefault(name, []).append(value)
            self._stop.wait(self.period_s)

    def stop(self) -> dict[str, dict[str, float]]:
        """Per process: the peak and the median RSS over the window (MiB)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        return {
            name: {"peak_mib": round(max(v), 1), "median_mib": round(statistics.median(v), 1), "samples": len(v)}
            for name, v in sorted(self.samples.items())
            if v
        }
