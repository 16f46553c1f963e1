"""``geonav bench language``: how much of what real describers say reaches the operation chain.

The ruler for the parser and op-chain generation on the 256 real CityNav descriptions of
``../shared/realdata`` (read in place; the repository holds only hand labels keyed by episode id,
``tests/fixtures/realdata_relation_labels.json``, schema :class:`LabelSet`). Every text is parsed
with the reasoner's offline parser, the map's landmark names as candidates, and its op chain is
read back into the relations it expresses (:func:`expressed`, the one place that maps chain
operations to relation kinds, table :data:`OP_KINDS`). A labelled relation is

- **carried** when the chain expresses its kind *with the right anchor* (the labelled landmark;
  for an ordinal the landmark counted from, else the line counted along; a relation to an unnamed
  thing, anchor null, needs the kind only);
- **present** when the chain expresses its kind with any anchor (what a kind-only count sees).

Besides the relations: target class (strict, and "vehicle"-tolerant as in
:mod:`services.reasoner.evaluation`), the target's own colours and its roof colours (each an exact
set), landmark recall, spurious landmarks and the exact landmark set.

The label schema is :mod:`services.bench.language_labels`, the chain reader
:mod:`services.bench.language_chain`; their names are re-exported here, the module the CLI and the
tests import.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from services.bench.language_chain import OP_KINDS, Expressed, carried, expressed, present
from services.bench.language_labels import (
    LABELS,
    REAL_TEXTS,
    LabelSet,
    RelationKind,
    RelationLabel,
    TextLabel,
    load_labels,
    load_texts,
)
from services.reasoner.parsing import InstructionParser, ParseDetail
from services.reasoner.policies.localize import chain_text
from shared.schemas.vocab import VEHICLE_CLASSES

__all__ = [
    "LABELS",
    "OP_KINDS",
    "REAL_TEXTS",
    "Expressed",
    "LabelSet",
    "LanguageResult",
    "RelationKind",
    "RelationLabel",
    "TextLabel",
    "TextScore",
    "carried",
    "expressed",
    "label_statistics",
    "load_labels",
    "load_texts",
    "markdown",
    "present",
    "run_language",
    "score_labels",
    "score_text",
    "summarise",
]


@dataclass
class TextScore:
    """One description: the parse against its label (no text: it stays in ../shared/realdata)."""

    episode_id: str
    class_ok: bool
    class_vehicle_ok: bool
    colours_ok: bool
    roof_ok: bool
    landmarks_ok: bool
    landmark_tp: int
    landmark_fn: int
    landmark_fp: int
    relations: list[dict[str, Any]] = field(default_factory=list)  # kind, anchor, carried, present
    chain: str = ""

    def row(self) -> dict[str, Any]:
        return asdict(self)


def score_text(episode_id: str, label: TextLabel, detail: ParseDetail, roads: Iterable[str] = ()) -> TextScore:
    """Score one parse (with its op chain) against the hand label (``roads``: the map's road names)."""
    t = detail.parsed.target
    got_cls = t.object_class
    generic = t.attributes.get("kind") == "vehicle" and got_cls in VEHICLE_CLASSES
    facts = expressed(detail.op_chain, roads)
    got, want = set(detail.parsed.landmarks), set(label.landmarks)
    return TextScore(
        episode_id=episode_id,
        class_ok=got_cls is label.target_class,
        class_vehicle_ok=got_cls is label.target_class or (generic and label.target_class in VEHICLE_CLASSES),
        colours_ok=set(t.colors) == set(label.colors),
        roof_ok=set(detail.roof_colors) == set(label.roof_colors),
        landmarks_ok=got == want,
        landmark_tp=len(got & want),
        landmark_fn=len(want - got),
        landmark_fp=len(got - want),
        relations=[
            {
                "kind": r.kind.value,
                "anchor": r.wanted_anchor(),
                "carried": carried(r, facts),
                "present": present(r, facts),
            }
            for r in label.relations
        ],
        chain=chain_text(detail.op_chain),
    )


def _rate(k: int, n: int) -> float:
    return round(k / n, 4) if n else 0.0


def label_statistics(labels: LabelSet) -> dict[str, dict[str, int]]:
    """Per kind: how many texts carry it and how many relations of it there are."""
    texts: Counter[str] = Counter()
    rels: Counter[str] = Counter()
    for lab in labels.labels.values():
        kinds = [r.kind.value for r in lab.relations]
        rels.update(kinds)
        texts.update(set(kinds))
    return {k.value: {"texts": texts[k.value], "relations": rels[k.value]} for k in RelationKind if rels[k.value]}


def summarise(rows: Sequence[TextScore]) -> dict[str, Any]:
    """Per-kind carried / present rates, and the class, colour and landmark figures."""
    n = len(rows)
    by_kind: dict[str, list[dict[str, Any]]] = defaultdict(list)
    texts_by_kind: dict[str, set[str]] = defaultdict(set)
    for r in rows:
        for rel in r.relations:
            by_kind[rel["kind"]].append(rel)
            texts_by_kind[rel["kind"]].add(r.episode_id)
    kinds = {}
    for k in RelationKind:
        rels = by_kind.get(k.value, [])
        if rels:
            kinds[k.value] = {
                "texts": len(texts_by_kind[k.value]),
                "relations": len(rels),
                "carried": _rate(sum(x["carried"] for x in rels), len(rels)),
                "present": _rate(sum(x["present"] for x in rels), len(rels)),
            }
    all_rels = [x for r in rows for x in r.relations]
    tp, fn, fp = (sum(getattr(r, a) for r in rows) for a in ("landmark_tp", "landmark_fn", "landmark_fp"))
    return {
        "texts": n,
        "relations": len(all_rels),
        "carried": _rate(sum(x["carried"] for x in all_rels), len(all_rels)),
        "present": _rate(sum(x["present"] for x in all_rels), len(all_rels)),
        "texts_all_carried": _rate(sum(all(x["carried"] for x in r.relations) for r in rows), n),
        "target_class": _rate(sum(r.class_ok for r in rows), n),
        "target_class_vehicle_tolerant": _rate(sum(r.class_vehicle_ok for r in rows), n),
        "colours_exact": _rate(sum(r.colours_ok for r in rows), n),
        "roof_colours_exact": _rate(sum(r.roof_ok for r in rows), n),
        "landmark_recall": _rate(tp, tp + fn),
        "landmark_spurious": _rate(fp, tp + fp),
        "landmarks_exact": _rate(sum(r.landmarks_ok for r in rows), n),
        "by_kind": kinds,
    }


def _pct(v: float) -> str:
    return f"{100 * v:.1f}"


def markdown(summary: Mapping[str, Any]) -> str:
    s = summary
    lines = [
        f"Language on real CityNav descriptions: {s['texts']} texts, {s['relations']} labelled relations",
        "",
        "| relation kind | texts | relations | carried % | present % |",
        "|---|---:|---:|---:|---:|",
    ]
    for k, b in s["by_kind"].items():
        lines.append(f"| {k} | {b['texts']} | {b['relations']} | {_pct(b['carried'])} | {_pct(b['present'])} |")
    lines.append(
        f"| **all** | {s['texts']} | {s['relations']} | {_pct(s['carried'])} | {_pct(s['present'])} |",
    )
    lines += [
        "",
        "carried: the chain expresses the kind with the labelled anchor; present: the kind with any anchor.",
        f"Texts whose every relation is carried: {_pct(s['texts_all_carried'])} %.",
        "",
        "| target class % | (vehicle-tolerant) % | colours exact % | roof colours exact % | landmark recall % "
        "| spurious % | landmark set exact % |",
        "|---:|---:|---:|---:|---:|---:|---:|",
        f"| {_pct(s['target_class'])} | {_pct(s['target_class_vehicle_tolerant'])} | {_pct(s['colours_exact'])} "
        f"| {_pct(s['roof_colours_exact'])} | {_pct(s['landmark_recall'])} | {_pct(s['landmark_spurious'])} "
        f"| {_pct(s['landmarks_exact'])} |",
    ]
    return "\n".join(lines)


@dataclass
class LanguageResult:
    rows: list[TextScore]
    summary: dict[str, Any]
    markdown: str


def score_labels(labels: LabelSet, texts: Mapping[str, str], parser: InstructionParser) -> list[TextScore]:
    """Parse every labelled text (in id order) and score it; a label without its text is an error."""
    missing = sorted(set(labels.labels) - set(texts))
    if missing:
        raise KeyError(f"{len(missing)} labelled ids have no text, e.g. {missing[0]}")
    known = labels.known()
    return [score_text(k, lab, parser.parse(texts[k], known), labels.roads) for k, lab in sorted(labels.labels.items())]


def run_language(
    texts_path: Path = REAL_TEXTS, labels_path: Path = LABELS, parser: InstructionParser | None = None
) -> LanguageResult:
    """Score the labelled real texts with the parser (the service's, MiniLM included, by default)."""
    if parser is None:
        from services.bench.localize import default_parser

        parser = default_parser()
    labels = load_labels(labels_path)
    rows = score_labels(labels, load_texts(texts_path), parser)
    summary = summarise(rows)
    return LanguageResult(rows, summary, markdown(summary))


if __name__ == "__main__":  # python -m services.bench.language …  (same as geonav bench language)
    import sys

    from services.cli.main import main

    raise SystemExit(main(["bench", "language", *sys.argv[1:]]))
