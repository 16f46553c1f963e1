"""Markdown formatting shared by the report's renderers: one spelling of a missing value and of a table.

Every renderer of ``docs/benchmarks.md`` writes numbers through these, so a figure that was not
measured reads "–" in every section instead of "None", "nan" or a crash.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any


def num(v: Any, digits: int = 1, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{float(v):.{digits}f}{unit}"


def ms(s: Mapping[str, Any] | None) -> str:
    """``median / p99 ms``."""
    if not s:
        return "–"
    return f"{num(s.get('median_ms'), 2)} / {num(s.get('p99_ms'), 2)}"


def table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines)


def cores(perf: Mapping[str, Any]) -> str:
    cpu = (perf.get("machine") or {}).get("cpu", "")
    m = re.search(r"\((\d+) cores\)", cpu)
    return f"{m.group(1)} CPU cores" if m else "this machine"


def hsg_size(perf: Mapping[str, Any], nodes: int) -> Mapping[str, Any] | None:
    for s in (perf.get("hsg") or {}).get("sizes", []):
        if s.get("target_nodes") == nodes:
            return dict(s)
    return None
