"""Section 1c of docs/benchmarks.md: language on the real texts, rendered from its results files.

``geonav bench language --docs docs --tag NAME`` writes ``docs/benchmarks/language-NAME.json`` (summary,
rows and how it was made) and re-renders the section; the first file in name order is the start, the
last the latest; a re-render of the whole document (``make bench``) renders it again from the files.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from services.bench import resultfiles

PATTERN = "language-*.json"
HEADING = "## 1c. Language on the real CityNav texts (`geonav bench language`)"
#: The section in a rendered document: from its heading to the next top-level section.
SECTION = re.compile(r"^## 1c\. .*?(?=^## )", re.S | re.M)


def results(docs_dir: Path) -> list[dict[str, Any]]:
    """The language results files under ``docs_dir/benchmarks``, in name order."""
    return resultfiles.load(docs_dir, f"benchmarks/{PATTERN}", lambda d: isinstance(d.get("summary"), dict))


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def table(start: dict[str, Any], after: dict[str, Any]) -> str:
    a, b = start["summary"], after["summary"]
    lines = [
        "| relation kind | relations | carried % start | carried % latest | present % latest |",
        "|---|---:|---:|---:|---:|",
    ]
    for kind, v in b["by_kind"].items():
        s = a["by_kind"].get(kind, {"carried": float("nan")})
        lines.append(
            f"| {kind} | {v['relations']} | {_pct(s['carried'])} | {_pct(v['carried'])} | {_pct(v['present'])} |"
        )
    lines.append(f"| **all** | {b['relations']} | {_pct(a['carried'])} | {_pct(b['carried'])} | {_pct(b['present'])} |")
    lines += [
        "",
        f"Texts whose every relation is carried: {_pct(a['texts_all_carried'])} % → {_pct(b['texts_all_carried'])} % "
        f"(n = {b['texts']}). Latest: target class {_pct(b['target_class'])} %, colours exact "
        f"{_pct(b['colours_exact'])} %, roof colours exact {_pct(b['roof_colours_exact'])} %, landmark recall "
        f"{_pct(b['landmark_recall'])} %.",
    ]
    return "\n".join(lines)


def _made(r: dict[str, Any]) -> str:
    meta = r.get("meta") or {}
    command = meta.get("command", "geonav bench language")
    return f"`docs/benchmarks/{r['_file']}` ({meta.get('label', 'no label')}; `{command}`, {meta.get('date', '?')})"


def section(docs_dir: Path) -> str:
    """The whole section (heading included), or a line saying how to produce it."""
    runs = results(docs_dir)
    head = [HEADING, ""]
    if not runs:
        return "\n".join([*head, "Not run yet: `geonav bench language --docs docs --tag NAME`.", ""])
    start, after = runs[0], runs[-1]
    text = [
        *head,
        "How many of the relations that the 256 real descriptions use (hand labels,",
        "`tests/fixtures/realdata_relation_labels.json`) the offline parser's operation chain carries: the",
        "right relation kind tied to the labelled landmark. **These are training numbers**: the parser's",
        "constructions were written by reading these texts' misses (see the tuning ledger), so they measure",
        "coverage of in-sample phrasings, not generalisation; the paraphrase suite (`geonav bench paraphrase`)",
        "and Localize on ground-truth graphs are the checks that the constructions carry over.",
        "",
        f"Start: {_made(start)}. Latest: {_made(after)}.",
        "",
        table(start, after),
        "",
    ]
    return "\n".join(text)


def write_section(docs_dir: Path) -> Path:
    """Re-render section 1c inside ``docs_dir/benchmarks.md`` (before section 2 when it is new)."""
    path = docs_dir / "benchmarks.md"
    doc = path.read_text() if path.exists() else ""
    new = section(docs_dir) + "\n"
    if SECTION.search(doc):
        doc = SECTION.sub(lambda _: new, doc, count=1)
    elif "\n## 2. " in doc:
        doc = doc.replace("\n## 2. ", "\n" + new + "## 2. ", 1)
    else:
        doc = doc + "\n" + new
    path.write_text(doc)
    return path
