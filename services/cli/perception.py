"""``geonav perception eval``: detector accuracy and speed on a world's episode trajectories."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from shared.errors import ConfigError, InvalidInput

CLASS_ORDER = ("car", "van_truck", "building", "parking_lot", "road", "ground", "tree_vegetation")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("perception", help="perception tools (accuracy evaluation)")
    ps = p.add_subparsers(dest="perception_command", metavar="SUBCOMMAND", required=True)
    e = ps.add_parser(
        "eval",
        help="detect frames rendered along episode trajectories and score them against ground truth",
        description="Render frames along the teacher paths of a world's episodes, run a detector backend and "
        "match detections to the ground-truth objects in view (same class, centroid within max(2 m, half "
        "the object's length)). Prints per-class precision, recall, colour accuracy, median and p90 centroid "
        "error in metres, and frames/s of the detector.",
    )
    e.add_argument("--world", type=Path, required=True, help="dataset directory (CityNav layout)")
    e.add_argument("--split", help="episode split (train, val_seen, val_unseen, test_unseen; default: all)")
    e.add_argument("--frames", type=int, default=200, help="number of frames, 1..100000 (default 200)")
    e.add_argument("--backend", default="classical", help="detector backend (default classical)")
    e.add_argument("--altitude", type=float, default=50.0, help="metres above ground, 5..300 (default 50)")
    e.add_argument("--image-size", type=int, default=512, help="frame side in pixels, 64..2048 (default 512)")
    e.add_argument("--labels", default="", help="';'-separated labels (default: every class)")
    e.add_argument("--batch", type=int, default=1, help="frames per detect call, 1..64 (default 1)")
    e.add_argument("--json", action="store_true", help="print the report as JSON")
    e.set_defaults(handler=_eval)


def _checked(args: argparse.Namespace) -> Any:
    from shared.schemas.vocab import Split

    if not 1 <= args.frames <= 100_000:
        raise InvalidInput(f"--frames must be in 1..100000, got {args.frames}")
    if not 5.0 <= args.altitude <= 300.0:
        raise InvalidInput(f"--altitude must be in 5..300 m, got {args.altitude}")
    if not 64 <= args.image_size <= 2048:
        raise InvalidInput(f"--image-size must be in 64..2048, got {args.image_size}")
    if not 1 <= args.batch <= 64:
        raise InvalidInput(f"--batch must be in 1..64, got {args.batch}")
    if not args.world.is_dir():
        raise InvalidInput(f"--world {args.world} is not a directory")
    if args.split is None:
        return None
    names = {"train": Split.TRAIN, **{s.value: s for s in Split}}
    if args.split not in names:
        raise InvalidInput(f"unknown split {args.split!r} (choose from {', '.join(sorted(names))})")
    return names[args.split]


def _eval(args: argparse.Namespace) -> int:
    split = _checked(args)
    from pydantic import ValidationError

    from services.perception.detector import create_detector
    from services.perception.evaluation import evaluate
    from services.perception.tools.sim_frames import eval_frames
    from shared.settings import PerceptionWorkerSettings

    try:
        settings = PerceptionWorkerSettings(backend=args.backend)
    except ValidationError as exc:
        raise ConfigError(f"bad worker setting: {exc.errors()[0]['msg']}") from None
    detector = create_detector(settings)
    detector.warmup()
    labels = [s.strip() for s in args.labels.split(";") if s.strip()]
    frames = (
        (f.frame, f.header, f.truth)
        for f in eval_frames(
            args.world, split=split, frames=args.frames, altitude=args.altitude, image_size=args.image_size
        )
    )
    board = evaluate(frames, detector, labels, batch=args.batch)
    report = {
        "world": str(args.world),
        "split": split.value if split else "all",
        "backend": args.backend,
        "altitude_m": args.altitude,
        "image_size": args.image_size,
        **board.summary(),
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(_table(report))
    return 0


def _fmt(v: Any) -> str:
    return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))


def _table(report: dict[str, Any]) -> str:
    lines = [
        f"{report['backend']} on {report['world']} ({report['split']}), {report['frames']} frames at "
        f"{report['altitude_m']:g} m, {report['image_size']}²: {_fmt(report['frames_per_s'])} frames/s",
        f"{'class':<16}{'tp':>6}{'fp':>6}{'fn':>6}{'precision':>11}{'recall':>8}{'colour':>8}{'med m':>8}{'p90 m':>8}",
    ]
    classes = report["classes"]
    for name in [c for c in CLASS_ORDER if c in classes] + [c for c in classes if c not in CLASS_ORDER]:
        s = classes[name]
        lines.append(
            f"{name:<16}{s['tp']:>6}{s['fp']:>6}{s['fn']:>6}{_fmt(s['precision']):>11}{_fmt(s['recall']):>8}"
            f"{_fmt(s['color_accuracy']):>8}{_fmt(s['median_error_m']):>8}{_fmt(s['p90_error_m']):>8}"
        )
    return "\n".join(lines)
