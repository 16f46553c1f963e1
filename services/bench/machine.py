"""A one-line description of the machine a benchmark ran on."""

from __future__ import annotations

import os
import platform
from datetime import UTC, datetime


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def describe() -> dict[str, str]:
    mem_gib = "?"
    try:
        with open("/proc/meminfo") as f:
            kib = int(f.readline().split()[1])
            mem_gib = f"{kib / 1024 / 1024:.0f}"
    except (OSError, ValueError, IndexError):
        pass
    gpu = "no GPU"
    try:
        import torch

        if torch.cuda.is_available():
            gpu = torch.cuda.get_device_name(0)
    except ImportError:
        pass
    return {
        "cpu": f"{cpu_model()} ({os.cpu_count()} cores)",
        "memory": f"{mem_gib} GiB",
        "gpu": gpu,
        "python": platform.python_version(),
        "os": platform.platform(terse=True),
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }


def line() -> str:
    d = describe()
    return f"{d['cpu']}, {d['memory']}, {d['gpu']}, Python {d['python']}, {d['os']} — {d['date']}"
