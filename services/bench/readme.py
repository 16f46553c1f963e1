"""README's "Where it stands" block, rendered from the results files (never typed by hand).

The block sits between two markers in README.md; ``geonav bench matrix --docs`` and ``geonav bench
all`` rewrite it, and ``tests/contract/test_readme_numbers.py`` fails when README.md and the results
files disagree. The headline is the held-out combination's test_unseen SR with its interval, beside
the tuned reference; the rest comes from the last ``make bench``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from services.bench import document, matrix_doc, report

BEGIN = "<!-- bench:headline:begin — generated from docs/benchmarks/*.json by `geonav bench readme`; do not edit -->"
END = "<!-- bench:headline:end -->"
README = Path("README.md")


def _load(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def render(docs: Path) -> str:
    parts = []
    runs = matrix_doc.results(docs)
    if runs:
        parts.append(matrix_doc.headline(runs))
    bench = _load(docs / report.RESULTS)
    if bench:
        rows = report._load_rows(docs, bench.get("nav"))
        parts.append(
            "From the last `make bench` (seed 11, grid/classic/plain — a world the tuning ledger lists, so its "
            "SR is a training number):\n\n" + document.headline(bench.get("perf"), bench.get("nav"), rows)
        )
    body = "\n\n".join(parts) or "(no results yet: run `make bench` and `geonav bench matrix --docs docs`)"
    return f"{BEGIN}\n{body}\n{END}"


def current(readme: Path = README) -> str | None:
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        return None
    start = text.index(BEGIN)
    return text[start : text.index(END, start) + len(END)]


def update(docs: Path, readme: Path = README) -> bool:
    """Rewrite the block in place; False when README has no markers (nothing is touched then)."""
    old = current(readme)
    if old is None:
        return False
    readme.write_text(readme.read_text().replace(old, render(docs)))
    return True
