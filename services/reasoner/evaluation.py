"""Parser accuracy against labelled descriptions: the real CityNav set, our held-out set, synthetic worlds.

Shared by the tests (which assert the targets) and the benchmark (which reports the figures).
Metrics: target class exactly right; target colours exactly right (as a set); landmark recall and
the share of spurious landmarks over all predicted; the primary landmark. For synthetic worlds the
ground truth comes from the world's own description constraints (class, colour, landmarks); a
building's colour there is its roof's, so the colour compared is the one the op chain filters on.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from services.reasoner.opchain import ChainSpec, target_color
from services.reasoner.parsing import InstructionParser, KnownLandmark, ParseDetail
from shared.schemas.instruction import ParsedInstruction
from shared.schemas.vocab import VEHICLE_CLASSES, ObjectClass

REPO = Path(__file__).resolve().parents[2]
REAL_TEXTS = REPO.parent / "shared" / "realdata" / "citynav_val_unseen_birmingham_block_5_instructions.jsonl"
REAL_LABELS = REPO / "tests" / "fixtures" / "reasoner" / "real_labels.json"
HELDOUT = REPO / "tests" / "fixtures" / "reasoner" / "heldout.json"


@dataclass
class Scores:
    n: int = 0
    cls: int = 0
    cls_vehicle: int = 0  # car ≡ van where the text only says "vehicle"
    colours: int = 0
    primary: int = 0
    primary_labelled: int = 0
    tp: int = 0
    fn: int = 0
    fp: int = 0

    def add(
        self,
        parsed: ParsedInstruction,
        classes: list[str],
        colours_ok: bool,
        landmarks: list[str],
        primary: list[str] | None = None,
    ) -> None:
        self.n += 1
        got = parsed.target.object_class
        self.cls += got.value in classes
        generic = parsed.target.attributes.get("kind") == "vehicle"
        self.cls_vehicle += got.value in classes or (
            generic and got in VEHICLE_CLASSES and any(ObjectClass(c) in VEHICLE_CLASSES for c in classes)
        )
        self.colours += colours_ok
        if primary is not None:
            self.primary_labelled += 1
            self.primary += parsed.primary_landmark in primary
        g, w = set(parsed.landmarks), set(landmarks)
        self.tp += len(g & w)
        self.fn += len(w - g)
        self.fp += len(g - w)

    def figures(self) -> dict[str, Any]:
        n = max(1, self.n)
        return {
            "n": self.n,
            "target_class": round(self.cls / n, 4),
            "target_class_vehicle_tolerant": round(self.cls_vehicle / n, 4),
            "target_colours_exact": round(self.colours / n, 4),
            "landmark_recall": round(self.tp / max(1, self.tp + self.fn), 4),
            "landmark_spurious": round(self.fp / max(1, self.tp + self.fp), 4),
            "primary_landmark": round(self.primary / max(1, self.primary_labelled), 4)
            if self.primary_labelled
            else None,
            "counts": asdict(self),
        }


def _same(parsed_colours: list[str], want: list[str]) -> bool:
    return sorted(set(parsed_colours)) == sorted(set(want))


def score_real(parser: InstructionParser, texts: Path = REAL_TEXTS, labels: Path = REAL_LABELS) -> Scores | None:
    """None when the real texts are not available (they are not in the repository)."""
    if not texts.exists():
        return None
    doc = json.loads(labels.read_text())
    by_id = {}
    for line in texts.read_text(encoding="utf-8").splitlines():
        row = json.loads(line)
        by_id[":".join(str(p) for p in row["episode_id"])] = row["instruction"]
    s = Scores()
    for key, lab in doc["labels"].items():
        parsed = parser.parse(by_id[key], doc["landmark_names"]).parsed
        ok = _same([c.value for c in parsed.target.colors], lab["colors"])
        s.add(parsed, [lab["class"]], ok, lab["landmarks"], [lab["primary"]])
    return s


def score_heldout(parser: InstructionParser, path: Path = HELDOUT) -> Scores:
    doc = json.loads(path.read_text())
    s = Scores()
    for item in doc["items"]:
        parsed = parser.parse(item["instruction"], doc["landmark_names"]).parsed
        ok = _same([c.value for c in parsed.target.colors], item["colors"])
        s.add(parsed, [item["class"]], ok, item["landmarks"])
    return s


def _chain_colour(detail: ParseDetail) -> str | None:
    t = detail.parsed.target
    spec = ChainSpec(target_class=t.object_class, target_colors=tuple(t.colors), roof_colors=detail.roof_colors)
    c = target_color(spec)
    return c.value if c else None


def score_synthetic(parser: InstructionParser, world: Path) -> Scores:
    """Every episode's first description of a world written by ``geonav world generate``."""
    objects = json.loads((world / "cityrefer" / "objects.json").read_text())
    described = json.loads((world / "cityrefer" / "processed_descriptions.json").read_text())
    episodes: list[dict[str, Any]] = []
    for f in sorted((world / "citynav").glob("citynav_*.json")):
        if not any(f.stem.endswith(s) for s in ("_easy", "_medium", "_hard")):
            episodes += json.loads(f.read_text())
    s = Scores()
    for e in episodes:
        map_name = f"{e['area']}_block_{e['block']}"
        oid = str(e["object_ids"][0])
        truth = described[map_name][oid][e["ann_ids"][0]]
        names = [
            KnownLandmark(o["name"], o.get("category") == "road") for o in objects[map_name].values() if o.get("name")
        ]
        detail = parser.parse(e["descriptions"][0], names)
        classes = next(c["classes"] for c in truth["constraints"] if c["kind"] == "class")
        colours = [c["color"] for c in truth["constraints"] if c["kind"] == "color"]
        ok = _chain_colour(detail) == (colours[0] if colours else None)
        s.add(detail.parsed, classes, ok, truth["landmarks"], truth["landmarks"] or None)
    return s
