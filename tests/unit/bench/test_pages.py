"""The per-service pages: each committed page is its renderer's output of the results file beside it.

Every ``docs/benchmarks/*.md`` must be a page of :data:`services.bench.pages.PAGES` and equal, byte
for byte, the rendering of its ``<page>.json`` — so no number on a page is kept by hand. A page
whose tool fails keeps its last results and costs the other pages nothing.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from services.bench import pages
from services.cli.main import main

DOCS = Path(__file__).resolve().parents[3] / "docs"
COMMITTED = sorted((DOCS / pages.FOLDER).glob("*.md"))


def test_every_page_in_docs_has_a_generator():
    names = {p.name for p in pages.PAGES}
    assert COMMITTED, "docs/benchmarks/ has no pages"
    assert {f.stem for f in COMMITTED} <= names, "a page without a generator is kept by hand: generate or delete it"


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.stem)
def test_a_committed_page_is_the_rendering_of_its_results_file(path: Path):
    page = next(p for p in pages.PAGES if p.name == path.stem)
    results = json.loads(path.with_suffix(".json").read_text())
    assert path.read_text() == pages.render(page, results), f"re-render: geonav bench pages --rerender ({path.name})"
    assert pages.BANNER.format(file=f"docs/{pages.FOLDER}/{path.stem}.json") in path.read_text()


def _page(name: str, measure: Any) -> pages.Page:
    return pages.Page(name, name.title(), f"tool {name}", "intro", measure, pages.flat_table, 1.0)


def test_a_failing_tool_keeps_its_last_results_and_the_other_pages_run(tmp_path, monkeypatch):
    def broken(quick: bool) -> dict[str, Any]:
        raise RuntimeError("tool crashed")

    monkeypatch.setattr(pages, "PAGES", (_page("a", broken), _page("b", lambda quick: {"x": 1.5, "n": 3})))
    folder = tmp_path / pages.FOLDER
    folder.mkdir()
    (folder / "a.json").write_text('{"figures": {"old": 1}}')
    assert pages.run(tmp_path, quick=True) == {"a": "failed", "b": "written"}
    assert json.loads((folder / "a.json").read_text()) == {"figures": {"old": 1}}
    saved = json.loads((folder / "b.json").read_text())
    assert saved["figures"] == {"x": 1.5, "n": 3} and saved["meta"]["quick"] is True
    text = (folder / "b.md").read_text()
    assert "| `x` | 1.5 |" in text and "| `n` | 3 |" in text and "shared with other engineers' work" in text
    assert text == pages.render(pages.PAGES[1], saved)


def test_the_cli_refuses_an_unknown_page(capsys):
    assert main(["bench", "pages", "--pages", "nope", "--docs", "/nonexistent"]) == 1
    assert "unknown page(s) nope" in capsys.readouterr().err
