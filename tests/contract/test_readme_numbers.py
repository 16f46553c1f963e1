"""README quotes no hand-kept numbers: its headline block is the one the results files render."""

from __future__ import annotations

import re
from pathlib import Path

from services.bench import readme

ROOT = Path(__file__).resolve().parents[2]
#: A measured figure: a number followed by a unit of a result (per cent, ms, frames/s, ×, episodes/min).
FIGURE = re.compile(r"\b\d+(?:\.\d+)?\s?(?:%|ms\b|frames/s|×|episodes/min)")


def _outside_block_and_code(text: str) -> str:
    block = readme.current(ROOT / "README.md") or ""
    text = text.replace(block, "")
    return re.sub(r"```.*?```", "", text, flags=re.S)


def test_the_headline_block_equals_what_the_results_files_render():
    block = readme.current(ROOT / "README.md")
    assert block is not None, "README.md lost its headline markers"
    assert block == readme.render(ROOT / "docs"), (
        "README's numbers differ from docs/benchmarks/*.json: run `geonav bench readme`"
    )


def test_no_measured_figure_is_typed_outside_the_generated_block():
    text = _outside_block_and_code((ROOT / "README.md").read_text())
    assert FIGURE.findall(text) == []
