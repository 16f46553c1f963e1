"""The perception page: ``geonav perception eval`` on the bench's fresh worlds, and frames/s per stage.

Accuracy comes from the evaluation command itself (``--json``), one world per fresh seed of the
matrix (never in the tuning ledger: the colour choices were made on seeds 3, 5 and 7), at the
default 50 m altitude; speed from ``python -m services.perception.backends.timing`` on the first of
those worlds, CPU time per stage because the wall clock on a shared machine also counts the wait for
a core. Both are run as the commands a reader would type, so the page is their output.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from services.bench.docfmt import num, table

COMMAND = (
    "geonav perception eval --world W --frames 200 --json OUT (W: each fresh seed's 2-block world); "
    "geonav perception eval --styles classic,summer,overcast,dusk --seed S --blocks 2 --frames 200 --json OUT "
    "(S: the first fresh seed); python -m services.perception.backends.timing --world W"
)
EVAL_FRAMES = {"full": 200, "quick": 20}
#: Every render style, the held-out one last; ``--quick`` keeps one tuned and the held-out one.
STYLES = {"full": "classic,summer,overcast,dusk", "quick": "classic,dusk"}
#: Classes whose colour the detector names (the others have no colour to score).
COLOURED = ("building", "car", "van_truck")


def _eval(world: Path, frames: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "eval.json"
        argv = [sys.executable, "-m", "services.cli", "perception", "eval", "--world", str(world)]
        argv += ["--frames", str(frames), "--json", str(out)]
        subprocess.run(argv, capture_output=True, text=True, check=True, timeout=1800)
        data: dict[str, Any] = json.loads(out.read_text())
    return data


def _styles(seed: int, frames: int, styles: str, work: Path) -> dict[str, Any]:
    """One generated world per render style (same seed and layout), measured, never tuned on."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "styles.json"
        argv = [sys.executable, "-m", "services.cli", "perception", "eval", "--styles", styles, "--seed", str(seed)]
        argv += ["--blocks", "2", "--work", str(work), "--frames", str(frames), "--json", str(out)]
        subprocess.run(argv, capture_output=True, text=True, check=True, timeout=3600)
        data: dict[str, Any] = json.loads(out.read_text())
    return data


def _timing(world: Path, quick: bool) -> dict[str, Any]:
    argv = [sys.executable, "-m", "services.perception.backends.timing", "--world", str(world)]
    done = subprocess.run([*argv, *(["--quick"] if quick else [])], capture_output=True, text=True, check=True)
    data: dict[str, Any] = json.loads(done.stdout)
    return data


def measure(quick: bool) -> dict[str, Any]:
    from services.bench.matrix import BENCH_SEEDS
    from services.bench.worlds import ensure_world, world_dir

    frames = EVAL_FRAMES["quick" if quick else "full"]
    out: dict[str, Any] = {"blocks": 2, "runs": []}
    worlds = []
    for seed in BENCH_SEEDS[:1] if quick else BENCH_SEEDS:
        world = ensure_world(world_dir(seed, 2), seed, 2)
        worlds.append(world)
        out["runs"].append({"seed": seed, "eval": _eval(world, frames)})
    kind = "quick" if quick else "full"
    out["styles"] = _styles(BENCH_SEEDS[0], frames, STYLES[kind], worlds[0].parent / "styles")
    out["timing"] = {"seed": (BENCH_SEEDS[0]), **_timing(worlds[0], quick)}
    return out


def _accuracy(run: Mapping[str, Any]) -> str:
    ev = run["eval"]
    body = []
    for name, c in (ev.get("classes") or {}).items():
        body.append(
            [
                name,
                f"{c.get('tp')}/{c.get('fp')}/{c.get('fn')}",
                num(c.get("precision"), 3),
                num(c.get("recall"), 3),
                num(c.get("color_accuracy"), 3) if name in COLOURED else "–",
                num(c.get("median_error_m"), 2),
                num(c.get("p90_error_m"), 2),
            ]
        )
    head = ["class", "TP/FP/FN", "precision", "recall", "colour accuracy", "median error (m)", "p90 error (m)"]
    return "\n".join(
        [
            f"### Seed {run['seed']}: {ev.get('frames')} frames at {num(ev.get('altitude_m'), 0)} m, "
            f"{ev.get('image_size')}² px, backend `{ev.get('backend')}`, split {ev.get('split')}",
            "",
            table(head, body),
            "",
            f"Detector speed during the evaluation: {num(ev.get('frames_per_s'))} frames/s wall, "
            f"{num(ev.get('frames_per_s_cpu'))} frames/s per CPU second.",
        ]
    )


def _cls(row: Mapping[str, Any], name: str, key: str) -> str:
    return num(((row.get("classes") or {}).get(name) or {}).get(key), 3)


def _per_style(figures: Mapping[str, Any]) -> str:
    rows = []
    for r in figures.get("styles") or []:
        style = f"{r['style']} (**held-out**)" if r.get("held_out") else str(r["style"])
        rows.append(
            [style, str(r.get("frames"))]
            + [_cls(r, "car", k) for k in ("precision", "recall", "color_accuracy", "color_top3")]
            + [_cls(r, "van_truck", k) for k in ("precision", "recall")]
            + [_cls(r, "building", k) for k in ("precision", "recall", "color_accuracy", "color_top3")]
            + [num(((r.get("classes") or {}).get("car") or {}).get("median_error_m"), 2)]
        )
    head = ["style", "frames", "car P", "car R", "car colour top-1", "car colour top-3", "van P", "van R"]
    head += ["building P", "building R", "roof colour top-1", "roof colour top-3", "car centroid error (m)"]
    return "\n".join(
        [
            f"### Per render style (seed {figures.get('seed')}, family {figures.get('family')}, "
            f"backend `{figures.get('backend')}`, 50 m)",
            "",
            "One world per style from the same seed and layout. The held-out style is measured here and "
            "never tuned on (docs/tuning-ledger.md).",
            "",
            table(head, rows),
        ]
    )


def _speed(t: Mapping[str, Any]) -> str:
    stages = t.get("stage_cpu_ms") or {}
    fps = t.get("stage_frames_per_s_cpu") or {}
    wall, cpu = t.get("wall_ms_per_frame") or {}, t.get("cpu_ms_per_frame") or {}
    return "\n".join(
        [
            f"### Speed per stage (seed {t.get('seed')}, {t.get('source')})",
            "",
            f"{t.get('frames')} frames × {t.get('passes')} passes, {t.get('detections_per_frame')} detections per "
            f"frame, OpenCV on one thread: {num(wall.get('median'), 2)} ms per frame wall "
            f"(range {num(wall.get('min'), 2)}–{num(wall.get('max'), 2)}), {num(cpu.get('median'), 2)} ms CPU "
            f"(range {num(cpu.get('min'), 2)}–{num(cpu.get('max'), 2)}); {num(t.get('frames_per_s_wall'))} "
            f"frames/s wall, {num(t.get('frames_per_s_cpu'))} frames/s per CPU second.",
            "",
            table(
                ["stage", "CPU ms per frame", "frames/s on one core (this stage alone)"],
                [[k, num(v, 2), num(fps.get(k))] for k, v in stages.items()],
            ),
        ]
    )


def render(figures: Mapping[str, Any]) -> str:
    parts = [_accuracy(run) for run in figures.get("runs", [])]
    if figures.get("styles"):
        parts.append(_per_style(figures["styles"]))
    if figures.get("timing"):
        parts.append(_speed(figures["timing"]))
    return "\n\n".join(parts) or "(no runs)"
