"""Speed of the ``classical`` backend: ``python -m services.perception.backends.timing [--world DIR]``.

One detector in this process, OpenCV on one thread (one worker = one core), frames decoded in
memory beforehand, so only ``detect`` is timed. Each pass over the frames is timed with the wall
clock *and* with this process's CPU time: on a machine shared with other work the wall clock
also counts the time the process waited for a core, the CPU time does not. The figures are the
median over passes, with the spread, and the CPU time of every stage of the pipeline (as
milliseconds per frame and as the frames/s one core would sustain on that stage alone). Report the
CPU figures on a loaded machine: they are what a worker pinned to one core would do; the report
carries the machine's load average over the run and OpenCV's thread count, since a figure means
little without them (run it under ``OMP_NUM_THREADS=1`` too: numpy's BLAS reads that at import).

Frames come from a simulator world (``--world``, the ``geonav perception eval`` selection at
``--altitude``) or, without one, from the self-contained synthetic frames of the unit tests.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from services.perception.backends.classical import ClassicalDetector
from services.perception.phrases import DEFAULT_LABELS
from shared.errors import GeoNavError
from shared.schemas.observation import ObservationHeader
from shared.settings import PerceptionWorkerSettings

Frames = list[tuple[np.ndarray, ObservationHeader]]


class StageClock:
    """Accumulates wall and CPU seconds per stage between successive marks."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = defaultdict(float)
        self.cpu: dict[str, float] = defaultdict(float)
        self.reset()

    def reset(self) -> None:
        self._w = time.perf_counter()
        self._c = time.process_time()

    def __call__(self, stage: str) -> None:
        w, c = time.perf_counter(), time.process_time()
        self.wall[stage] += w - self._w
        self.cpu[stage] += c - self._c
        self._w, self._c = w, c


def load_frames(world: Path | None, n: int, altitude: float) -> tuple[str, Frames]:
    if world is not None:
        from services.perception.tools.sim_frames import eval_frames

        frames = [(f.frame, f.header) for f in eval_frames(world, split=None, frames=n, altitude=altitude)]
        return f"simulator world {world}, {altitude:g} m", frames
    from services.perception.synthetic import make_frame

    return "synthetic frames (services.perception.synthetic)", [
        (s.frame, s.header) for s in (make_frame(i, step=i, altitude=altitude) for i in range(n))
    ]


def measure(frames: Frames, repeat: int) -> dict[str, Any]:
    """Time ``repeat`` passes of one detector over ``frames`` (median and spread per frame)."""
    cv2.setNumThreads(1)
    detector = ClassicalDetector(PerceptionWorkerSettings())
    detector.warmup()
    labels = list(DEFAULT_LABELS)
    walls: list[float] = []
    cpus: list[float] = []
    detections = 0
    stages = StageClock()
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        for frame, header in frames:
            detections += len(detector.detect([frame], [header], labels)[0])
        walls.append((time.perf_counter() - w0) / len(frames))
        cpus.append((time.process_time() - c0) / len(frames))
    detector.clock = stages
    for frame, header in frames:  # one more pass, instrumented per stage
        stages.reset()
        detector.detect([frame], [header], labels)
    n = len(frames)
    load = os.getloadavg()

    def ms(values: list[float]) -> dict[str, float]:
        return {
            "median": round(statistics.median(values) * 1000, 2),
            "min": round(min(values) * 1000, 2),
            "max": round(max(values) * 1000, 2),
        }

    return {
        "frames": n,
        "passes": repeat,
        "image_size": int(frames[0][0].shape[0]),
        "opencv_threads": cv2.getNumThreads(),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "load_average_1_5_15": [round(v, 2) for v in load],
        "detections_per_frame": round(detections / (n * repeat), 1),
        "wall_ms_per_frame": ms(walls),
        "cpu_ms_per_frame": ms(cpus),
        "frames_per_s_wall": round(1.0 / statistics.median(walls), 1),
        "frames_per_s_cpu": round(1.0 / statistics.median(cpus), 1),
        "stage_cpu_ms": {k: round(v / n * 1000, 2) for k, v in stages.cpu.items()},
        # what one core could sustain if a stage ran alone: frames per CPU second of that stage
        "stage_frames_per_s_cpu": {k: round(n / v, 1) if v > 0 else None for k, v in stages.cpu.items()},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m services.perception.backends.timing", description=__doc__)
    ap.add_argument("--world", type=Path, help="dataset directory (CityNav layout); default: synthetic frames")
    ap.add_argument("--frames", type=int, default=100, help="frames per pass (default 100)")
    ap.add_argument("--repeat", type=int, default=5, help="passes (default 5)")
    ap.add_argument("--altitude", type=float, default=50.0, help="metres above ground (default 50)")
    ap.add_argument("--quick", action="store_true", help="20 frames, 2 passes")
    args = ap.parse_args(argv)
    if args.quick:
        args.frames, args.repeat = 20, 2
    if not 1 <= args.frames <= 10_000 or not 1 <= args.repeat <= 100:
        return _fail("--frames must be in 1..10000 and --repeat in 1..100")
    if args.world is not None and not args.world.is_dir():
        return _fail(f"--world {args.world} is not a directory")
    try:
        source, frames = load_frames(args.world, args.frames, args.altitude)
    except GeoNavError as exc:
        return _fail(str(exc))
    sys.stdout.write(json.dumps({"source": source, **measure(frames, args.repeat)}, indent=2) + "\n")
    return 0


def _fail(message: str) -> int:
    """One line on stderr and exit status 1 (bad command-line input)."""
    sys.stderr.write(f"timing: {message}\n")
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
