"""HSG scaling: insert-with-merge and the 4-operation chain at 1k, 10k and 100k object nodes.

Reuses the memory service's benchmark (:mod:`services.memory.bench`): the same toy city (parking
lots of 6 rows × 30 cars on a road grid), the same detections, the same naive all-pairs baseline
(every spatial lookup a scan over all nodes; the chain's ``get_child_nodes`` evaluated over every
landmark–object pair). What this module adds is the size sweep, and one trick that keeps 100k
affordable: the graph is a :class:`NaiveSceneGraph` built once with the indexed lookups and timed
with ``scan`` off (indexed) and on (naive) — the naive state is the same graph, so the baseline never
has to be built with its own quadratic inserts. Every naive figure is measured, none extrapolated;
the naive samples are smaller (a few frames), and the report says how many.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from services.bench.stats import summary_ms
from services.memory.bench import NaiveSceneGraph, chain4, detection, naive_run, populate
from services.memory.hsg.query import QueryExecutor
from services.memory.toyscene import TruthObject, letters, toy_city
from shared.schemas.detection import Detection
from shared.schemas.query import QueryRequest

CARS_PER_LOT = 6 * 30
LOT_PITCH_M = 200.0
UNSEEN_LOTS = 4
FRAME = 30  # detections per frame, as in the memory benchmark


@dataclass(frozen=True)
class ScalePlan:
    """How much to time at one size (fewer repetitions for the naive side and the quick mode)."""

    nodes: int
    merge_frames: int = 16
    insert_frames: int = 12
    naive_frames: int = 2
    naive_detections: int = 10
    chain_runs: int = 100
    naive_chain_runs: int = 3


def plans(sizes: tuple[int, ...], quick: bool) -> list[ScalePlan]:
    if quick:
        return [ScalePlan(n, 6, 4, 1, 10, 20, 1) for n in sizes]
    return [ScalePlan(n, naive_chain_runs=3 if n <= 10_000 else 1) for n in sizes]


def lots_for(nodes: int) -> int:
    """Parking lots whose cars make at least ``nodes`` object nodes."""
    return max(1, math.ceil(nodes / CARS_PER_LOT))


def _per_detection(graph: NaiveSceneGraph, frames: list[list[Detection]], step: int) -> tuple[list[float], int]:
    times = []
    for dets in frames:
        t = time.perf_counter()
        graph.apply(dets, step)
        times.append((time.perf_counter() - t) / max(1, len(dets)))
        step += 1
    return times, step


def _timed(fn: Callable[[], object], n: int) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def _ratio(naive: dict[str, float], fast: dict[str, float]) -> float:
    return round(naive["median_ms"] / fast["median_ms"], 1) if fast["median_ms"] > 0 else float("nan")


def measure(plan: ScalePlan, seed: int = 11) -> dict[str, Any]:
    """Every figure at one size: build, merge and insert per detection, the 4-op chain, vs naive."""
    lots = lots_for(plan.nodes)
    cells = math.ceil(math.sqrt(lots + UNSEEN_LOTS))
    scene = toy_city(seed, size_m=cells * LOT_PITCH_M, lots=lots + UNSEEN_LOTS, n_rows=6, per_row=30)
    unseen = {f"Lot {letters(lots + i)} Parking" for i in range(UNSEEN_LOTS)}
    known = [o for o in scene.objects if o.key.split("/")[0] not in unseen]
    new = [o for o in scene.objects if o.key.split("/")[0] in unseen]
    graph = NaiveSceneGraph(scene.priors)
    build_s = populate(graph, known, 1)
    rng = random.Random(2)

    def frames_of(objs: list[TruthObject], n: int, size: int) -> list[list[Detection]]:
        return [[detection(o, rng) for o in objs[i * size : (i + 1) * size]] for i in range(n)]

    resight = [[detection(o, rng) for o in rng.sample(known, FRAME)] for _ in range(plan.merge_frames)]
    naive_resight = [[detection(o, rng) for o in rng.sample(known, plan.naive_detections)]]
    naive_resight *= plan.naive_frames
    fresh = frames_of(new, plan.insert_frames, FRAME)
    naive_fresh = frames_of(new[::-1], plan.naive_frames, plan.naive_detections)  # other cars than `fresh`
    step = 100_000
    merge_fast, step = _per_detection(graph, resight, step)
    insert_fast, step = _per_detection(graph, fresh, step)
    graph.scan = True
    merge_naive, step = _per_detection(graph, naive_resight, step)
    insert_naive, step = _per_detection(graph, naive_fresh, step)
    graph.scan = False

    lot = f"Lot {letters(lots // 2)} Parking"
    req = QueryRequest.model_validate({"chain": chain4(lot)})
    ex = QueryExecutor(graph)
    result = ex.run(req)
    naive_result = naive_run(ex, req)
    if naive_result.candidates != result.candidates:
        raise AssertionError(f"naive and indexed chains disagree at {plan.nodes} nodes")
    chain_fast = _timed(lambda: ex.run(req), plan.chain_runs)
    chain_naive = _timed(lambda: naive_run(ex, req), plan.naive_chain_runs)

    out: dict[str, Any] = {
        "target_nodes": plan.nodes,
        "object_nodes": len(known),  # when the timing starts (the inserts add a few hundred)
        "landmarks": len(scene.priors.landmarks),
        "edges": graph.counts()["edges"],
        "build_s": round(build_s, 2),
        "merge": summary_ms(merge_fast),
        "merge_naive": summary_ms(merge_naive),
        "insert": summary_ms(insert_fast),
        "insert_naive": summary_ms(insert_naive),
        "chain4": summary_ms(chain_fast),
        "chain4_naive": summary_ms(chain_naive),
        "chain4_candidates": len(result.candidates),
        "samples": {
            "merge_detections": plan.merge_frames * FRAME,
            "insert_detections": plan.insert_frames * FRAME,
            "naive_detections": plan.naive_frames * plan.naive_detections,
            "chain_runs": plan.chain_runs,
            "naive_chain_runs": plan.naive_chain_runs,
        },
    }
    for key in ("merge", "insert", "chain4"):
        out[f"{key}_ratio"] = _ratio(out[f"{key}_naive"], out[key])
    return out


def run(sizes: tuple[int, ...] = (1_000, 10_000, 100_000), quick: bool = False) -> dict[str, Any]:
    """The sweep; one size's failure is recorded, not fatal (the other sizes still report)."""
    out: dict[str, Any] = {"sizes": []}
    for plan in plans(sizes, quick):
        t = time.perf_counter()
        figures = measure(plan)
        figures["wall_s"] = round(time.perf_counter() - t, 1)
        out["sizes"].append(figures)
    out["median_of"] = "per-detection times over frames of 30 (naive: frames of 10)"
    return out


def ratio_at(result: dict[str, Any], nodes: int, key: str) -> float | None:
    for s in result.get("sizes", []):
        if s["target_nodes"] == nodes:
            value = s.get(key)
            return float(value) if value is not None else None
    return None
