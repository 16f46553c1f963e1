"""Results files kept beside the documents (``docs/benchmarks/<name>-<tag>.json``), read back in order.

The language section and the matrix section are both rendered from every run on file, first to
last, and a file name orders them (tag them ``1-…``, ``2-…``); one reader, so both skip a broken
file the same way instead of failing the whole document on it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any


def load(docs_dir: Path, pattern: str, wanted: Callable[[dict[str, Any]], bool]) -> list[dict[str, Any]]:
    """Every ``docs_dir/pattern`` file that is a JSON object ``wanted`` accepts, in file-name order,
    each with its file name under ``_file``; a file that is not valid JSON is skipped."""
    out = []
    for path in sorted(docs_dir.glob(pattern), key=lambda p: p.name):
        try:
            data = json.loads(path.read_text())
        except ValueError:
            continue
        if isinstance(data, dict) and wanted(data):
            out.append({**data, "_file": path.name})
    return out
