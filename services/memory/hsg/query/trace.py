"""The readable trace, as in the paper's fallback examples."""

from __future__ import annotations

from shared.schemas.query import (
    TraceStep,
)


def count_nodes(n: int) -> str:
    return f"{n} node" if n == 1 else f"{n} nodes"


def trace_line(t: TraceStep) -> str:
    head = f"{t.method}({t.detail})"
    if t.fallback:
        return f"{head} → 0 → fallback ({t.note}): {count_nodes(t.count)}"
    if t.count == 0:
        return f"{head} → 0 ({t.note})" if t.note else f"{head} → 0"
    return f"{head} → {count_nodes(t.count)}"


def join_trace(lines: list[str]) -> str:
    return "; ".join(lines[:-1]) + (". " if len(lines) > 1 else "") + lines[-1]
