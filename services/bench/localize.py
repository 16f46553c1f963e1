"""``geonav bench localize``: parser → op chain → scene-graph query, scored on ground-truth scene graphs.

Navigation success hides *why* an episode failed. This benchmark takes perception and flight out
of the loop: for every episode of a split it builds the scene graph memory would build if
perception were perfect (the memory service's own :class:`SceneGraph` over the map's priors, fed
one :class:`Detection` per ground-truth object with its class, colour and world outline), parses
the description with the reasoner's offline parser (every landmark name of the map a candidate),
takes the op chain the parser built (:mod:`services.reasoner.opchain`) and runs it with memory's
:class:`QueryExecutor` (relaxation on, the UAV at the episode start). An episode is a success when
the chosen node lies within 20 m of the target (what Localize needs for SR) and exact when the
chosen node *is* the target's node.

Scores are broken down by constraint kind (every kind of the description's ground-truth
constraints, from ``processed_descriptions.json``) and by template (the describer's template is
the target group plus the set of relation kinds, which is what is reported when no template id is
stored). Parse accuracy is measured against the same constraints: target class, the colour the
chain filters on, and the primary landmark (the landmark of the anchoring constraint, see
:func:`anchor_of`).

``radius_m`` gives the variant closer to a real episode: only the objects within that many metres
of the anchor landmark are in the graph (what a Search around it would have seen).
"""

from __future__ import annotations

import math
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import shapely

from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.query import QueryExecutor
from services.reasoner.opchain import ChainSpec, target_color
from services.reasoner.parsing import InstructionParser, ParseDetail
from services.reasoner.policies.localize import chain_text
from services.simulator.datasets.citynav import CityNavDataset
from services.simulator.world import Dataset, DatasetEpisode, GroundTruthObject, World
from shared.geometry import Point2D
from shared.schemas.detection import Detection
from shared.schemas.query import QueryRequest, QueryResult
from shared.schemas.vocab import VEHICLE_CLASSES, Color, ObjectClass, Split

SUCCESS_M = 20.0
#: Constraint kinds that carry no relation (the target's own class and colour).
OWN_KINDS = frozenset({"class", "color"})
#: Which constraint anchors the target, and the field naming its landmark: the lot it is in, then a
#: named place it is next to / behind / in front of / on a side of / across from (a place over a road,
#: as the hand-labelled real CityNav descriptions have it), then the road it is counted along, at the
#: corner of, on or fronting.
ANCHOR_ORDER: tuple[tuple[str, str], ...] = (
    ("in_lot", "landmark"),
    ("next_to", "landmark"),
    ("behind", "landmark"),
    ("in_front_of", "landmark"),
    ("side_of", "landmark"),
    ("across_from", "landmark"),
    ("nth_from_corner", "road"),
    ("corner", "road"),
    ("on_road", "road"),
    ("fronts", "road"),
    ("road_side", "road"),
)
#: What a description's target is, by class (the describer's template groups).
GROUPS: dict[ObjectClass, str] = {
    ObjectClass.CAR: "vehicle",
    ObjectClass.VAN_TRUCK: "vehicle",
    ObjectClass.BUILDING: "building",
    ObjectClass.PARKING_LOT: "lot",
}


@dataclass(frozen=True)
class LocalizePlan:
    """What to score: a dataset directory's split, optionally a limited graph around the anchor."""

    world: Path
    split: Split | None = Split.TEST_UNSEEN  # None: every split
    radius_m: float | None = None
    limit: int | None = None
    semantic: bool = True


@dataclass
class EpisodeScore:
    """One episode: what the parser and the query did, and whether it found the target."""

    episode_id: str
    map_name: str
    template: str
    kinds: list[str]
    instruction: str
    anchor: str | None
    primary: str | None
    class_ok: bool
    colour_ok: bool
    primary_ok: bool
    chain: str
    found: bool
    node_id: str | None
    target_node: str | None
    distance_m: float | None
    success: bool
    exact: bool
    relaxed: bool
    trace: str
    graph_objects: int
    query_ms: float

    def row(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class LocalizeResult:
    rows: list[EpisodeScore]
    summary: dict[str, Any]
    markdown: str
    wall_s: float


# --- the ground-truth scene graph --------------------------------------------------------------


def object_colour(o: GroundTruthObject) -> Color | None:
    """What a perfect detector reads from the air: a building's roof colour, else the body colour."""
    raw = o.attr("roof_color") if o.object_class is ObjectClass.BUILDING else o.attr("color")
    try:
        return Color(str(raw)) if raw else None
    except ValueError:
        return None


def detection_of(o: GroundTruthObject) -> Detection | None:
    """A perfect detection of a ground-truth object (None when its outline is unusable)."""
    if len(o.polygon) < 3:
        return None
    pts = np.array([(p.x, p.y) for p in o.polygon], dtype=np.float64)
    poly = shapely.Polygon(pts)
    if not poly.is_valid or poly.area <= 0:
        return None
    (_, _), (w, h), angle = cv2.minAreaRect((pts - pts.mean(axis=0)).astype(np.float32))
    theta = math.radians(angle)
    if w < h:
        w, h, theta = h, w, theta + math.pi / 2
    colour = object_colour(o)
    return Detection(
        label=o.object_class,
        score=1.0,
        box_px=[0.0, 0.0, 1.0, 1.0],
        world_polygon=[Point2D(float(x), float(y)) for x, y in pts],
        centroid=Point2D(o.position.x, o.position.y),
        color=colour,
        color_confidence=1.0 if colour is not None else 0.0,
        length_m=float(w),
        width_m=float(h),
        heading_rad=float(math.atan2(math.sin(theta), math.cos(theta))),
        area_m2=float(poly.area),
    )


@dataclass
class GroundTruthGraph:
    graph: SceneGraph
    node_of: dict[int, str] = field(default_factory=dict)  # ground-truth object id → object node id


def build_graph(world: World, keep: Callable[[GroundTruthObject], bool] | None = None) -> GroundTruthGraph:
    """The scene graph of a map as perfect perception would leave it (every object seen once)."""
    graph = SceneGraph(world.priors())
    objs: list[GroundTruthObject] = []
    dets: list[Detection] = []
    for o in world.objects:
        if keep is not None and not keep(o):
            continue
        d = detection_of(o)
        if d is not None:
            objs.append(o)
            dets.append(d)
    out = GroundTruthGraph(graph)
    if not dets:
        return out
    before = set(graph.objects)
    stats = graph.apply(dets, step=0)
    if stats.skipped == 0 and stats.on_road == 0 and not stats.merged:
        out.node_of = {o.id: nid for o, nid in zip(objs, stats.created, strict=True)}
        return out
    # Some detection merged or was skipped: match nodes back to objects by centroid.
    by_pos = {(round(n.centroid[0], 3), round(n.centroid[1], 3)): n.id for n in graph.objects.values()}
    for o in objs:
        nid = by_pos.get((round(o.position.x, 3), round(o.position.y, 3)))
        if nid is not None and nid not in before:
            out.node_of[o.id] = nid
    return out


# --- ground truth of a description ---------------------------------------------------------------


def kinds_of(constraints: Sequence[Mapping[str, Any]]) -> list[str]:
    return sorted({str(c.get("kind")) for c in constraints if c.get("kind") not in OWN_KINDS})


def anchor_of(constraints: Sequence[Mapping[str, Any]]) -> str | None:
    """The landmark the target is anchored to: the first of :data:`ANCHOR_ORDER` present."""
    by_kind = {str(c.get("kind")): c for c in constraints}
    for kind, key in ANCHOR_ORDER:
        c = by_kind.get(kind)
        if c is not None and c.get(key):
            return str(c[key])
    return None


def template_of(target_class: ObjectClass, constraints: Sequence[Mapping[str, Any]]) -> str:
    """The describer's template key: target group and relation kinds (no template id is stored)."""
    group = GROUPS.get(target_class, target_class.value)
    return f"{group}: {' + '.join(kinds_of(constraints)) or '-'}"


def _classes(constraints: Sequence[Mapping[str, Any]]) -> set[str]:
    for c in constraints:
        if c.get("kind") == "class":
            return {str(x) for x in c.get("classes", [])}
    return set()


def _colour(constraints: Sequence[Mapping[str, Any]]) -> str | None:
    for c in constraints:
        if c.get("kind") == "color" and c.get("color"):
            return str(c["color"])
    return None


def class_correct(detail: ParseDetail, classes: set[str]) -> bool:
    """The parsed class is one of the constraint's (a generic "vehicle" stands for car or van)."""
    t = detail.parsed.target
    if t.object_class.value in classes:
        return True
    generic = t.attributes.get("kind") == "vehicle" and t.object_class in VEHICLE_CLASSES
    return generic and any(ObjectClass(c) in VEHICLE_CLASSES for c in classes)


def chain_colour(detail: ParseDetail) -> str | None:
    """The colour the chain filters on (a building's is its roof's)."""
    t = detail.parsed.target
    spec = ChainSpec(target_class=t.object_class, target_colors=tuple(t.colors), roof_colors=detail.roof_colors)
    c = target_color(spec)
    return c.value if c else None


# --- scoring -----------------------------------------------------------------------------------


class Scorer:
    """Scores the episodes of one dataset; graphs are built once per map (or per anchor)."""

    def __init__(self, dataset: Dataset, parser: InstructionParser, radius_m: float | None = None) -> None:
        self.dataset = dataset
        self.parser = parser
        self.radius_m = radius_m
        self._graphs: dict[tuple[str, str | None], GroundTruthGraph] = {}
        self._names: dict[str, list[str]] = {}

    def names(self, world: World) -> list[str]:
        if world.name not in self._names:
            self._names[world.name] = [lm.name for lm in world.landmarks]
        return self._names[world.name]

    def graph(self, world: World, anchor: str | None) -> GroundTruthGraph:
        key = (world.name, anchor if self.radius_m is not None else None)
        g = self._graphs.get(key)
        if g is None:
            g = build_graph(world, self._keep(world, anchor))
            self._graphs[key] = g
        return g

    def _keep(self, world: World, anchor: str | None) -> Callable[[GroundTruthObject], bool] | None:
        if self.radius_m is None or anchor is None:
            return None
        lm = next((lm for lm in world.landmarks if lm.name == anchor), None)
        if lm is None:
            return None
        region = shapely.Polygon([(p.x, p.y) for p in lm.polygon]).buffer(self.radius_m)
        shapely.prepare(region)

        def keep(o: GroundTruthObject) -> bool:
            return bool(region.contains(shapely.Point(o.position.x, o.position.y)))

        return keep

    def score(self, ep: DatasetEpisode) -> EpisodeScore:
        world = self.dataset.world(ep.map_name)
        target = world.object(ep.object_id)
        cons = list(ep.constraints)
        anchor = anchor_of(cons)
        detail = self.parser.parse(ep.instruction, self.names(world))
        gtg = self.graph(world, anchor)
        chain = detail.op_chain
        t0 = time.perf_counter()
        result = QueryExecutor(gtg.graph).run(
            QueryRequest(chain=chain, relax=True, uav_position=Point2D(ep.start_pose.x, ep.start_pose.y))
        )
        query_ms = (time.perf_counter() - t0) * 1000.0
        target_node = gtg.node_of.get(ep.object_id)
        dist = _distance(result, ep.target_position)
        colour = _colour(cons)
        return EpisodeScore(
            episode_id=ep.episode_id,
            map_name=ep.map_name,
            template=template_of(target.object_class, cons),
            kinds=kinds_of(cons),
            instruction=ep.instruction,
            anchor=anchor,
            primary=detail.parsed.primary_landmark,
            class_ok=class_correct(detail, _classes(cons)),
            colour_ok=chain_colour(detail) == colour,
            primary_ok=detail.parsed.primary_landmark == anchor,
            chain=chain_text(chain),
            found=result.found,
            node_id=result.node_id,
            target_node=target_node,
            distance_m=None if dist is None else round(dist, 2),
            success=dist is not None and dist <= SUCCESS_M,
            exact=result.node_id is not None and result.node_id == target_node,
            relaxed=result.relaxed,
            trace=result.trace_text,
            graph_objects=len(gtg.graph.objects),
            query_ms=round(query_ms, 3),
        )


def _distance(result: QueryResult, target: Point2D) -> float | None:
    if not result.found or result.position is None:
        return None
    return math.hypot(result.position.x - target.x, result.position.y - target.y)


# --- the report ----------------------------------------------------------------------------------


def _rate(rows: Sequence[EpisodeScore], key: Callable[[EpisodeScore], bool]) -> float:
    return round(sum(1 for r in rows if key(r)) / len(rows), 4) if rows else 0.0


def _block(rows: Sequence[EpisodeScore]) -> dict[str, Any]:
    return {
        "n": len(rows),
        "success": _rate(rows, lambda r: r.success),
        "exact": _rate(rows, lambda r: r.exact),
        "found": _rate(rows, lambda r: r.found),
        "relaxed": _rate(rows, lambda r: r.relaxed),
        "class": _rate(rows, lambda r: r.class_ok),
        "colour": _rate(rows, lambda r: r.colour_ok),
        "primary": _rate(rows, lambda r: r.primary_ok),
    }


def summarise(rows: Sequence[EpisodeScore]) -> dict[str, Any]:
    """Rates overall, per constraint kind and per template, and the query latency."""
    by_kind: dict[str, list[EpisodeScore]] = defaultdict(list)
    by_template: dict[str, list[EpisodeScore]] = defaultdict(list)
    for r in rows:
        for k in r.kinds:
            by_kind[k].append(r)
        by_template[r.template].append(r)
    ms = np.array([r.query_ms for r in rows], dtype=np.float64)
    latency = {"mean": round(float(ms.mean()), 3), "p95": round(float(np.percentile(ms, 95)), 3)} if len(ms) else {}
    return {
        "all": _block(rows),
        "by_kind": {k: _block(v) for k, v in sorted(by_kind.items())},
        "by_template": {k: _block(v) for k, v in sorted(by_template.items())},
        "query_ms": latency,
    }


def _pct(v: float) -> str:
    return f"{100 * v:.1f}"


def _table(title: str, blocks: Mapping[str, Mapping[str, Any]]) -> list[str]:
    lines = [
        f"| {title} | n | SR ≤ 20 m % | exact node % | relaxed % | class % | colour % | primary % |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, b in blocks.items():
        lines.append(
            f"| {name} | {b['n']} | {_pct(b['success'])} | {_pct(b['exact'])} | {_pct(b['relaxed'])} | "
            f"{_pct(b['class'])} | {_pct(b['colour'])} | {_pct(b['primary'])} |"
        )
    return lines


def markdown(summary: Mapping[str, Any], header: str = "") -> str:
    lines = [header] if header else []
    lines += _table("split", {"all": summary["all"]})
    if summary.get("query_ms"):
        q = summary["query_ms"]
        lines += ["", f"Query latency on the ground-truth graph: mean {q['mean']:.2f} ms, p95 {q['p95']:.2f} ms."]
    lines += ["", *_table("constraint kind", summary["by_kind"])]
    lines += ["", *_table("template", summary["by_template"])]
    return "\n".join(lines)


def failures(rows: Iterable[EpisodeScore], n: int = 20) -> list[EpisodeScore]:
    """The first ``n`` unsuccessful episodes (for reading their chains and traces)."""
    return [r for r in rows if not r.success][:n]


def score_dataset(
    dataset: Dataset,
    parser: InstructionParser,
    split: Split | None = None,
    radius_m: float | None = None,
    limit: int | None = None,
) -> list[EpisodeScore]:
    """The core: score a dataset's episodes of ``split`` (all splits when None), in id order."""
    episodes = sorted(dataset.episodes(split=split), key=lambda e: e.episode_id)
    if limit is not None:
        episodes = episodes[:limit]
    scorer = Scorer(dataset, parser, radius_m)
    return [scorer.score(ep) for ep in episodes]


def default_parser(semantic: bool = True) -> InstructionParser:
    """The reasoner's offline parser as the service builds it (MiniLM for unknown nouns, optional)."""
    if not semantic:
        return InstructionParser()
    from services.reasoner.semantic import shared_classifier

    return InstructionParser(shared_classifier())


def run_localize(plan: LocalizePlan, parser: InstructionParser | None = None) -> LocalizeResult:
    """Score every episode of the plan's split (``limit``: only the first N)."""
    t0 = time.perf_counter()
    parser = parser or default_parser(plan.semantic)
    dataset = CityNavDataset(plan.world, splits=None if plan.split is None else [plan.split])
    rows = score_dataset(dataset, parser, plan.split, plan.radius_m, plan.limit)
    summary = summarise(rows)
    split = "all" if plan.split is None else plan.split.value
    summary["split"] = split
    summary["world"] = str(plan.world)
    summary["radius_m"] = plan.radius_m
    summary["maps"] = sorted(Counter(r.map_name for r in rows))
    wall = time.perf_counter() - t0
    summary["wall_s"] = round(wall, 2)
    head = f"Localize on ground truth: {plan.world} · {split} · {len(rows)} episodes"
    if plan.radius_m is not None:
        head += f" · objects within {plan.radius_m:g} m of the anchor"
    return LocalizeResult(rows, summary, markdown(summary, head + "\n"), wall)


if __name__ == "__main__":  # python -m services.bench.localize --seed N …  (same as geonav bench localize)
    import sys

    from services.cli.main import main

    raise SystemExit(main(["bench", "localize", *sys.argv[1:]]))
