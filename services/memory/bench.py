"""Memory benchmarks: merge-and-insert and a 4-operation chain at 10,000 object nodes, each against a
naive all-pairs baseline in the same run, SCM rendering at 1024², and the store's commit cost.

    .venv/bin/python -m services.memory.bench [--quick] [--json PATH] [--png docs/img/memory_scm.png]

The scene is :mod:`services.memory.toyscene` scaled up: parking lots of 6 rows × 30 cars on a road
grid (56 lots = 10,080 cars). Detections are the ground-truth rectangles with centimetre jitter
(the camera is not what is measured here). The naive baselines run the same code with the spatial
indexes replaced by scans over every node (merge candidates, neighbour relations, landmark
relations) and, for the chain, with every relation evaluated over all (landmark, object) pairs
instead of read from the stored edges; both must give the same answers, which is checked.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from services.memory.episode import EpisodeMemory
from services.memory.hsg.graph import SceneGraph
from services.memory.hsg.merge import Sighting
from services.memory.hsg.nodes import LandmarkNode, ObjectNode
from services.memory.hsg.query import ChildStep, Context, QueryExecutor
from services.memory.hsg.rules import landmark_object_relations
from services.memory.scm.render import ScmRenderer
from services.memory.scm.state import CognitiveMap
from services.memory.store import Store
from services.memory.toyscene import TruthObject, batch, lawnmower, letters, rectangle, toy_city
from shared.geometry import Point2D, Pose4D
from shared.schemas.detection import Detection
from shared.schemas.memory import MemoryEpisodeInit
from shared.schemas.query import QueryRequest
from shared.settings.memory import MemorySettings


def chain4(lot: str) -> list[dict[str, Any]]:
    """The 4-operation chain of the paper's appendix example, on one parking lot."""
    return [
        {"method": "get_geonode_by_name", "args": [lot]},
        {"method": "get_child_nodes", "kwargs": {"relation_type": "contains"}},
        {"method": "filter_by_class", "args": ["vehicle"]},
        {"method": "filter_by_attribute", "args": ["color", "red"]},
    ]


def detection(obj: TruthObject, rng: random.Random, jitter: float = 0.05) -> Detection:
    cx, cy = obj.centre[0] + rng.gauss(0, jitter), obj.centre[1] + rng.gauss(0, jitter)
    heading = obj.heading + rng.gauss(0, 0.01)
    return Detection(
        label=obj.object_class,
        score=0.85,
        box_px=[0, 0, 1, 1],
        world_polygon=[Point2D(*p) for p in rectangle((cx, cy), obj.length, obj.width, heading)],
        centroid=Point2D(cx, cy),
        color=obj.color,
        color_confidence=0.8,
        length_m=obj.length,
        width_m=obj.width,
        heading_rad=(heading + math.pi / 2) % math.pi - math.pi / 2,
    )


def frames(objects: list[TruthObject], size: int, rng: random.Random) -> Iterator[list[Detection]]:
    for i in range(0, len(objects), size):
        yield [detection(o, rng) for o in objects[i : i + size]]


# --- the naive all-pairs variants ----------------------------------------------------------


class NaiveSceneGraph(SceneGraph):
    """The same graph; once ``scan`` is set, every spatial lookup is a scan over all nodes."""

    scan = False

    def objects_within(self, x: float, y: float, r: float) -> Iterator[tuple[ObjectNode, float]]:
        if not self.scan:
            yield from super().objects_within(x, y, r)
            return
        for node in list(self.objects.values()):
            d = math.hypot(node.centroid[0] - x, node.centroid[1] - y)
            if d <= r:
                yield node, d

    def landmarks_within(self, geom: shapely.Geometry, r: float) -> list[LandmarkNode]:
        if not self.scan:
            return super().landmarks_within(geom, r)
        return [lm for lm in self._lm_list if float(shapely.distance(geom, lm.geom)) <= r]

    def _landmark_candidates(self, node: ObjectNode, reach: float) -> np.ndarray:
        if not self.scan:
            return super()._landmark_candidates(node, reach)
        return np.arange(len(self._lm_list))


class NaiveChildStep(ChildStep):
    """get_child_nodes with the landmark→object rules evaluated over every object (no stored edges)."""

    def run(self, ctx: Context, cur: list[str]) -> list[str]:
        g = ctx.graph
        out: set[str] = set()
        for u in cur:
            lm = g.node(u)
            if not isinstance(lm, LandmarkNode):
                continue
            geoms = np.array([lm.geom], dtype=object)
            corners = np.array([shapely.MultiPoint(lm.corners)], dtype=object)
            for o in g.objects.values():
                rels = landmark_object_relations(o, [lm], geoms, corners, ctx.rules)
                if any(rel in self.relations for _, rel in rels):
                    out.add(o.id)
        return ctx.ordered(out)


def naive_run(ex: QueryExecutor, req: QueryRequest) -> Any:
    from services.memory.hsg import query as q
    from shared.schemas.query import GetChildNodes, OpParams

    def naive_children(p: OpParams) -> q.Step:
        assert isinstance(p, GetChildNodes)
        return NaiveChildStep(tuple(p.relation_type))

    saved = q.STEPS[GetChildNodes]
    q.STEPS[GetChildNodes] = naive_children
    try:
        return ex.run(req)
    finally:
        q.STEPS[GetChildNodes] = saved


# --- measurements --------------------------------------------------------------------------


def timed(fn: Callable[[], object], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def populate(graph: SceneGraph, objects: list[TruthObject], seed: int) -> float:
    rng = random.Random(seed)
    t = time.perf_counter()
    for step, dets in enumerate(frames(objects, 60, rng)):
        graph.apply(dets, step)
    return time.perf_counter() - t


def bench_merge(quick: bool) -> dict[str, Any]:
    """Populate 10,080 cars (56 lots), then time re-sightings (merges) and cars in 4 unseen lots (inserts)."""
    lots = 12 if quick else 56
    scene = toy_city(11, size_m=800.0 if quick else 1600.0, lots=lots + 4, n_rows=6, per_row=30)
    unseen = {f"Lot {letters(lots + i)} Parking" for i in range(4)}
    known = [o for o in scene.objects if o.key.split("/")[0] not in unseen]
    new = [o for o in scene.objects if o.key.split("/")[0] in unseen]
    fast, naive = SceneGraph(scene.priors), NaiveSceneGraph(scene.priors)
    build_s = populate(fast, known, 1)
    populate(naive, known, 1)  # filled with the indexed lookups (the same state), then switched to scans
    naive.scan = True
    assert len(fast.objects) == len(naive.objects) == len(known)
    rng = random.Random(2)
    out: dict[str, Any] = {"object_nodes": len(fast.objects), "landmarks": len(scene.priors.landmarks)}
    out["build_10k_s"] = build_s
    frame = 30
    resight = [[detection(o, rng) for o in rng.sample(known, frame)] for _ in range(8 if quick else 16)]
    fresh = [[detection(o, rng) for o in new[i : i + frame]] for i in range(0, min(len(new), 12 * frame), frame)]
    step = 10_000

    def per_detection(g: SceneGraph, frames: list[list[Detection]], expect_new: bool) -> list[float]:
        nonlocal step
        times = []
        for dets in frames:
            t = time.perf_counter()
            stats = g.apply(dets, step)
            times.append((time.perf_counter() - t) / len(dets))
            step += 1
            assert (stats.merged, stats.created)[not expect_new] == [], "unexpected merge decision"
        return times

    for name, frames, expect_new in (("merge", resight, False), ("insert", fresh, True)):
        fast_t = per_detection(fast, frames, expect_new)
        naive_t = per_detection(naive, [f[:10] for f in frames[:2]], expect_new)
        out[f"{name}_ms_per_detection"] = statistics.median(fast_t) * 1e3
        out[f"{name}_ms_per_detection_range"] = [min(fast_t) * 1e3, max(fast_t) * 1e3]
        out[f"{name}_naive_ms_per_detection"] = statistics.median(naive_t) * 1e3
        out[f"{name}_speedup"] = statistics.median(naive_t) / statistics.median(fast_t)
    # the merge decision alone (candidate search + gate + score), without the edge refresh
    sightings = [Sighting.of(d, i) for i, d in enumerate(resight[0])]
    t = time.perf_counter()
    for s in sightings:
        list(fast._merge_candidates(s))
    out["merge_decision_ms_per_detection"] = (time.perf_counter() - t) / len(sightings) * 1e3
    out["_graph"] = fast
    out["_scene"] = scene
    return out


def bench_query(graph: SceneGraph, quick: bool) -> dict[str, Any]:
    lot = "Lot C Parking" if quick else "Lot AC Parking"
    req = QueryRequest.model_validate({"chain": chain4(lot)})
    ex = QueryExecutor(graph)
    result = ex.run(req)
    assert result.found and not result.relaxed, result.trace_text
    fast = timed(lambda: ex.run(req), 50 if quick else 200)
    naive_result = naive_run(ex, req)
    assert naive_result.candidates == result.candidates
    naive = timed(lambda: naive_run(ex, req), 2 if quick else 5)
    case5 = [
        {"method": "get_geonode_by_name", "args": [lot]},
        {"method": "get_child_nodes", "kwargs": {"relation_type": "contains"}},
        {"method": "filter_by_class", "args": ["car"]},
        {"method": "select_ordinal", "kwargs": {"position": "middle", "from_side": "north", "unit": "row"}},
        {"method": "filter_by_attribute", "args": ["color", "red"]},
        {"method": "filter_by_relation", "kwargs": {"relation": "between", "object_class": "car"}},
    ]
    req6 = QueryRequest.model_validate({"chain": case5})
    six = timed(lambda: ex.run(req6), 20 if quick else 100)
    return {
        "chain4_ms": statistics.median(fast) * 1e3,
        "chain4_p95_ms": float(np.percentile(fast, 95)) * 1e3,
        "chain4_naive_ms": statistics.median(naive) * 1e3,
        "chain4_speedup": statistics.median(naive) / statistics.median(fast),
        "chain4_candidates": len(result.candidates),
        "chain6_case5_ms": statistics.median(six) * 1e3,
        "chain4_trace": result.trace_text,
    }


def bench_render(graph: SceneGraph, scene: Any, quick: bool) -> dict[str, Any]:
    cmap = CognitiveMap(scene.priors)
    for k, pose in enumerate(lawnmower(scene, stride=60.0)[:60]):
        cmap.add_observation(k, pose, 0.0, 512)
    renderer = ScmRenderer(graph.landmark_nodes())
    objects = list(graph.objects.values())
    n = 10 if quick else 40
    renderer.render(cmap, objects, 1024)  # warm the static layer
    raster = timed(lambda: renderer.render(cmap, objects, 1024), n)
    png = timed(lambda: renderer.png(cmap, objects, 1024), n)
    window = timed(lambda: renderer.png(cmap, objects, 1024, 200.0), n)
    return {
        "render_1024_ms": statistics.median(raster) * 1e3,
        "render_png_1024_ms": statistics.median(png) * 1e3,
        "render_png_1024_p95_ms": float(np.percentile(png, 95)) * 1e3,
        "render_png_1024_window200_ms": statistics.median(window) * 1e3,
        "png_bytes": len(renderer.png(cmap, objects, 1024)),
        "objects_drawn": len(objects),
    }


def bench_render_block(quick: bool) -> dict[str, Any]:
    """A CityNav-sized block (400 m, 11 landmarks, 6 lots of 3 × 30 cars) after a 60-step sweep."""
    scene = toy_city(9, size_m=400.0, lots=6, n_rows=3, per_row=30, van_share=0.1)
    graph = SceneGraph(scene.priors)
    populate(graph, scene.objects, 3)
    cmap = CognitiveMap(scene.priors)
    for k, pose in enumerate(lawnmower(scene, stride=40.0)[:60]):
        cmap.add_observation(k, pose, 0.0, 512)
    renderer = ScmRenderer(graph.landmark_nodes())
    objects = list(graph.objects.values())
    renderer.render(cmap, objects, 1024)
    n = 10 if quick else 40
    png = timed(lambda: renderer.png(cmap, objects, 1024), n)
    raster = timed(lambda: renderer.render(cmap, objects, 1024), n)
    return {
        "block_objects": len(objects),
        "block_landmarks": len(scene.priors.landmarks),
        "block_render_1024_ms": statistics.median(raster) * 1e3,
        "block_render_png_1024_ms": statistics.median(png) * 1e3,
        "block_render_png_1024_p95_ms": float(np.percentile(png, 95)) * 1e3,
    }


def bench_store(quick: bool) -> dict[str, Any]:
    scene = toy_city(3)
    batches = [batch("b", k, scene.objects, p) for k, p in enumerate(lawnmower(scene)[:30])]
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as d:
        for mode in ("FULL", "NORMAL"):
            st = Store(Path(d) / f"{mode}.sqlite", mode)
            st.put_episode("b", b"{}", "h", 0)
            times = []
            for b in batches[: 10 if quick else 30]:
                payload = b.to_bytes()
                t = time.perf_counter()
                st.append_batch("b", b.step, payload, None)
                times.append(time.perf_counter() - t)
            st.close()
            out[f"commit_{mode.lower()}_ms"] = statistics.median(times) * 1e3
    out["batch_json_kb"] = statistics.mean(len(b.to_bytes()) for b in batches) / 1024
    return out


def bench_snapshot(graph: SceneGraph, scene: Any) -> dict[str, Any]:
    t = time.perf_counter()
    view = graph.view("bench")
    view_s = time.perf_counter() - t
    json_mb = len(view.model_dump_json()) / 1e6
    init = MemoryEpisodeInit(priors=scene.priors)
    mem = EpisodeMemory("bench", init, MemorySettings())
    mem.graph = graph
    t = time.perf_counter()
    blob = mem.snapshot()
    dump_s = time.perf_counter() - t
    t = time.perf_counter()
    EpisodeMemory.restore("bench", init, MemorySettings(), blob, [])
    return {
        "snapshot_mb": len(blob) / 1e6,
        "snapshot_s": dump_s,
        "restore_from_snapshot_s": time.perf_counter() - t,
        "hsg_view_s": view_s,
        "hsg_json_mb": json_mb,
        "hsg_edges": len(view.edges),
    }


def write_png(path: Path) -> None:
    """The SCM pictures for the docs: a small block after a search sweep, and a 150 m window."""
    scene = toy_city(5, size_m=400.0, lots=4, n_rows=3, per_row=14, van_share=0.12)
    init = MemoryEpisodeInit(priors=scene.priors)
    mem = EpisodeMemory("doc", init, MemorySettings())
    rng = random.Random(4)
    poses = lawnmower(scene, stride=50.0)
    for k, pose in enumerate(poses[:34]):
        mem.apply(batch("doc", k, scene.objects, Pose4D(*pose), rng=rng, embedding_noise=0.02))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(mem.png(1024, None))
    path.with_name(path.stem + "_window" + path.suffix).write_bytes(mem.png(1024, 150.0))


def run(quick: bool = False) -> dict[str, Any]:
    """Every figure of docs/benchmarks/memory.md."""
    merge = bench_merge(quick)
    graph, scene = merge.pop("_graph"), merge.pop("_scene")
    out = {**merge, **bench_query(graph, quick), **bench_render(graph, scene, quick), **bench_render_block(quick)}
    out.update(bench_store(quick))
    out.update(bench_snapshot(graph, scene))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    p.add_argument("--quick", action="store_true", help="fewer nodes and repetitions (a smoke run)")
    p.add_argument("--json", type=Path, help="also write the figures to this file")
    p.add_argument("--png", type=Path, help="write the documentation SCM picture here")
    args = p.parse_args(argv)
    figures = run(args.quick)
    text = json.dumps(figures, indent=2)
    sys.stdout.write(text + "\n")
    if args.json:
        args.json.write_text(text + "\n")
    if args.png:
        write_png(args.png)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
