"""Reasoner benchmark: parser accuracy and speed, offline decision latency, Search efficiency.

    .venv/bin/python -m services.reasoner.bench [--quick] [--world DIR ...] [--json OUT]

``--world`` takes directories written by ``geonav world generate`` (synthetic descriptions with
ground truth); without it the synthetic figures are skipped. Timings are medians and 95th
percentiles of repeated in-process calls; "http" timings go through the whole FastAPI app
(validation, routing, serialisation) over ``httpx.ASGITransport``, without a socket.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from services.reasoner.evaluation import REAL_TEXTS, score_heldout, score_real, score_synthetic
from services.reasoner.parsing import InstructionParser
from services.reasoner.policies import POLICIES, PolicyContext
from services.reasoner.policies.grid import Grid, encode_explored, footprint_half_side
from shared.schemas import (
    PLANAR_MOVES,
    BoundsModel,
    DecisionRequest,
    Landmark,
    ObjectSummary,
    Rationale,
    ScmLayers,
    Strategy,
    SubGoal,
)
from shared.settings import ReasonerSettings

BOUNDS = BoundsModel(x_min=0, y_min=0, x_max=400, y_max=400)
LANDMARKS = [
    Landmark(name="One Stop", category="building", polygon=[(200, 200), (260, 200), (260, 240), (200, 240)]),
    Landmark(name="Walsall Road", category="road", polygon=[(0, 150), (400, 150), (400, 160), (0, 160)]),
    Landmark(name="McDonald's", category="building", polygon=[(330, 170), (360, 170), (360, 190), (330, 190)]),
]
TEXT = "The black car between a red car and a white car in the parking lot north of the One Stop building"


def _timed(fn: Callable[[], object], repeats: int) -> dict[str, float]:
    samples = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t) * 1000.0)
    samples.sort()
    return {
        "median_ms": round(statistics.median(samples), 3),
        "p95_ms": round(samples[min(len(samples) - 1, int(0.95 * len(samples)))], 3),
        "n": repeats,
    }


def accuracy(worlds: list[Path]) -> dict[str, Any]:
    parser = InstructionParser()
    real = score_real(parser)
    out: dict[str, Any] = {
        "real_citynav": real.figures() if real is not None else f"skipped: {REAL_TEXTS} not found",
        "held_out": score_heldout(parser).figures(),
    }
    synth = [score_synthetic(parser, w) for w in worlds]
    if synth:
        total = synth[0]
        for s in synth[1:]:
            for k in vars(total):
                setattr(total, k, getattr(total, k) + getattr(s, k))
        out["synthetic"] = {**total.figures(), "worlds": [str(w) for w in worlds]}
    else:
        out["synthetic"] = "skipped: no --world given"
    return out


def parser_speed(repeats: int) -> dict[str, Any]:
    parser = InstructionParser()
    texts = [TEXT]
    names = [lm.name for lm in LANDMARKS]
    if REAL_TEXTS.exists():
        texts = [json.loads(line)["instruction"] for line in REAL_TEXTS.read_text().splitlines()]
        names = json.loads(
            (Path(__file__).resolve().parents[2] / "tests/fixtures/reasoner/real_labels.json").read_text()
        )["landmark_names"]
    i = iter(range(10**9))
    one = _timed(lambda: parser.parse(texts[next(i) % len(texts)], names), repeats)
    many = [f"Landmark {k} {w}" for k, w in enumerate(["Road", "Avenue", "Hall", "Stores", "Park"] * 200)]
    parser.parse(texts[0], many)  # the grounder for a name list is built once and cached
    big = _timed(lambda: parser.parse(texts[next(i) % len(texts)], many), max(10, repeats // 10))
    huge = [f"Place {k} {w}" for k, w in enumerate(["Road", "Avenue", "Hall", "Stores", "Park"] * 1000)]
    cold = _timed(lambda: InstructionParser().parse(texts[0], huge), 3)
    return {
        "instruction_vs_14_names": one,
        "instruction_vs_1000_names": big,
        "first_parse_vs_5000_names_incl_grounder_build": cold,
    }


def _layers(cell: float, n_objects: int) -> ScmLayers:
    grid = Grid.blank(BOUNDS.to_bounds(), cell)
    grid.mark(grid.explored, 200, 120, 50)
    rng = np.random.default_rng(0)
    objs = [
        ObjectSummary(
            id=f"o{k}",
            **{"class": "car" if k % 3 else "building"},
            color=["white", "black", "red", "gray"][k % 4],
            position=(float(rng.uniform(0, 400)), float(rng.uniform(0, 400))),
            confidence=0.4,
        )
        for k in range(n_objects)
    ]
    h, w = grid.shape
    return ScmLayers(
        bounds=BOUNDS, cell_m=cell, width=w, height=h, explored_b64=encode_explored(grid.explored), objects=objs
    )


def _request(stage: Strategy, scm: ScmLayers | None, pose: tuple[float, float]) -> DecisionRequest:
    return DecisionRequest(
        episode_id="bench",
        step=10,
        stage=stage,
        sub_goal=SubGoal(goal="bench", strategy=stage, landmark="One Stop"),
        instruction=TEXT,
        landmarks=LANDMARKS,
        map_bounds=BOUNDS,
        pose=(pose[0], pose[1], 55.0, math.pi / 2),
        ground_level=5.0,
        rationale=Rationale(),
        stage_steps=5,
        stage_trail=[(pose[0], pose[1] - 5.0 * k, 55.0, math.pi / 2) for k in range(5, 0, -1)],
        scm=scm,
    )


def decision_latency(repeats: int) -> dict[str, Any]:
    settings = ReasonerSettings(semantic_classes=False)
    parser = InstructionParser()
    scm = _layers(1.0, 200)
    cases = {
        "navigate": _request(Strategy.NAVIGATE, None, (20.0, 20.0)),
        "search_scm_400x400_cells_200_objects": _request(Strategy.SEARCH, scm, (230.0, 150.0)),
        "search_no_scm": _request(Strategy.SEARCH, None, (230.0, 150.0)),
        "localize": _request(Strategy.LOCALIZE, scm, (230.0, 190.0)),
    }
    out: dict[str, Any] = {}
    for name, req in cases.items():

        def call(req: DecisionRequest = req) -> None:
            detail = parser.parse(req.instruction, [lm.name for lm in req.landmarks])
            POLICIES.get(req.stage.value)().decide(req, PolicyContext(settings, detail))

        out[name] = _timed(call, repeats)
    out["http"] = asyncio.run(_http_latency(cases, max(10, repeats // 2)))
    return out


async def _http_latency(cases: dict[str, DecisionRequest], repeats: int) -> dict[str, Any]:
    import httpx

    from services.reasoner.app import create_app

    app = create_app(ReasonerSettings(semantic_classes=False), use_bus=False)
    out: dict[str, Any] = {}
    async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://bench") as c:
        for name, req in cases.items():
            body = json.dumps(req.json_dict()).encode()
            samples = []
            for _ in range(repeats):
                t = time.perf_counter()
                r = await c.post("/v1/decide", content=body, headers={"content-type": "application/json"})
                samples.append((time.perf_counter() - t) * 1000.0)
                assert r.status_code == 200, r.text
            samples.sort()
            out[name] = {
                "median_ms": round(statistics.median(samples), 3),
                "p95_ms": round(samples[min(len(samples) - 1, int(0.95 * len(samples)))], 3),
                "n": repeats,
                "body_kb": round(len(body) / 1024, 1),
            }
    return out


def search_efficiency() -> dict[str, Any]:
    """Navigate then Search to completion from fixed starts; steps, path and coverage."""
    settings = ReasonerSettings(semantic_classes=False)
    parser = InstructionParser()
    scenarios = {
        "building_any_side": ("the white car next to the One Stop", "One Stop", (20.0, 20.0)),
        "building_north_side": ("the white car parked north of the One Stop", "One Stop", (20.0, 20.0)),
        "road_stretch_near_mcdonalds": (
            "the blue van on Walsall Road across from McDonald's",
            "Walsall Road",
            (20.0, 380.0),
        ),
    }
    out: dict[str, Any] = {}
    for name, (text, landmark, start) in scenarios.items():
        detail = parser.parse(text, [lm.name for lm in LANDMARKS])
        grid = Grid.blank(BOUNDS.to_bounds(), 2.0)
        x, y = start
        half = footprint_half_side(50.0, math.pi / 2)
        steps = {"Navigate": 0, "Search": 0}
        for stage in (Strategy.NAVIGATE, Strategy.SEARCH):
            stage_steps = 0
            trail = [(x, y, 55.0, math.pi / 2)]  # every pose of the stage, the current one last
            while stage_steps < 200:
                grid.mark(grid.explored, x, y, half)
                h, w = grid.shape
                scm = ScmLayers(
                    bounds=BOUNDS, cell_m=2.0, width=w, height=h, explored_b64=encode_explored(grid.explored)
                )
                req = DecisionRequest(
                    episode_id=name,
                    step=0,
                    stage=stage,
                    sub_goal=SubGoal(goal="b", strategy=stage, landmark=landmark),
                    instruction=text,
                    landmarks=LANDMARKS,
                    map_bounds=BOUNDS,
                    pose=(x, y, 55.0, math.pi / 2),
                    ground_level=5.0,
                    rationale=Rationale(),
                    stage_steps=stage_steps,
                    stage_trail=trail,
                    scm=scm,
                )
                d = POLICIES.get(stage.value)().decide(req, PolicyContext(settings, detail))
                if d.stage_done or not d.actions:
                    last = d.reasoning
                    break
                for a in d.actions:
                    dx, dy = PLANAR_MOVES[a]
                    x, y = x + dx, y + dy
                    stage_steps += 1
                    grid.mark(grid.explored, x, y, half)
                    trail.append((x, y, 55.0, math.pi / 2))
            steps[stage.value] = stage_steps
        out[name] = {"navigate_steps": steps["Navigate"], "search_steps": steps["Search"], "search_end": last[:160]}
    return out


def run(quick: bool, worlds: list[Path]) -> dict[str, Any]:
    repeats = 30 if quick else 200
    started = time.perf_counter()
    report = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip()
        + f", python {platform.python_version()}",
        "quick": quick,
        "accuracy": accuracy(worlds),
        "parser_speed": parser_speed(repeats),
        "offline_decision_latency": decision_latency(repeats),
        "search_efficiency": search_efficiency(),
    }
    report["wall_s"] = round(time.perf_counter() - started, 1)
    return report


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--world", type=Path, action="append", default=[], help="a `geonav world generate` directory")
    p.add_argument("--json", type=Path, help="also write the report here")
    args = p.parse_args(argv)
    for w in args.world:
        if not (w / "cityrefer" / "objects.json").exists():
            p.error(f"{w} is not a `geonav world generate` directory (no cityrefer/objects.json)")
    report = run(args.quick, args.world)
    text = json.dumps(report, indent=2)
    print(text)  # noqa: T201 — the benchmark's output
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
