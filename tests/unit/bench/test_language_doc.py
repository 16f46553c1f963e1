"""Section 1c renders from the language results files and replaces itself in the document."""

from __future__ import annotations

import json
from pathlib import Path

from services.bench import language_doc


def summary(carried: float) -> dict:
    kind = {"texts": 2, "relations": 3, "carried": carried, "present": 1.0}
    return {
        "texts": 2,
        "relations": 3,
        "carried": carried,
        "present": 1.0,
        "texts_all_carried": carried / 2,
        "target_class": 1.0,
        "colours_exact": 1.0,
        "roof_colours_exact": 1.0,
        "landmark_recall": 1.0,
        "by_kind": {"between": kind},
    }


def write(docs: Path, tag: str, carried: float) -> None:
    (docs / "benchmarks").mkdir(parents=True, exist_ok=True)
    doc = {"summary": summary(carried), "rows": [], "meta": {"label": tag, "command": "c", "date": "d"}}
    (docs / "benchmarks" / f"language-{tag}.json").write_text(json.dumps(doc))


def test_the_section_is_the_first_file_against_the_last_and_replaces_itself(tmp_path: Path) -> None:
    assert "Not run yet" in language_doc.section(tmp_path)
    write(tmp_path, "1-start", 0.5)
    write(tmp_path, "2-after", 0.75)
    (tmp_path / "benchmarks.md").write_text("# B\n\n## 1b. x\n\n## 2. Speed\n\ny\n")
    language_doc.write_section(tmp_path)
    doc = (tmp_path / "benchmarks.md").read_text()
    assert "| between | 3 | 50.0 | 75.0 | 100.0 |" in doc and doc.index("## 1c.") < doc.index("## 2. Speed")
    write(tmp_path, "3-later", 1.0)
    language_doc.write_section(tmp_path)
    again = (tmp_path / "benchmarks.md").read_text()
    assert again.count("## 1c.") == 1 and "| between | 3 | 50.0 | 100.0 | 100.0 |" in again
    assert again.endswith("## 2. Speed\n\ny\n")
