"""``geonav perception eval``: detector accuracy and speed on a world's episode trajectories."""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from collections.abc import Iterable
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
        "error in metres, and frames/s of the detector. With --styles, one world per render style (generated "
        "from --seed, or one --world per style in the same order) and one row per style; the held-out style "
        "is marked.",
    )
    e.add_argument(
        "--world",
        type=Path,
        action="append",
        default=[],
        help="dataset directory (CityNav layout); with --styles, one per style",
    )
    e.add_argument(
        "--styles",
        default="",
        help="','-separated render styles: a per-style report (e.g. classic,summer,overcast,dusk)",
    )
    e.add_argument("--seed", type=int, help="with --styles: generate the worlds from this seed")
    e.add_argument("--family", default="grid", help="with --styles: layout family of generated worlds (default grid)")
    e.add_argument("--blocks", type=int, default=2, help="with --styles: blocks per generated world, 1..16 (default 2)")
    e.add_argument("--size-m", type=float, default=400.0, help="with --styles: block side in metres (default 400)")
    e.add_argument(
        "--work", type=Path, help="with --styles: where generated worlds are kept (default: a temporary directory)"
    )
    e.add_argument("--split", help="episode split (train, val_seen, val_unseen, test_unseen; default: all)")
    e.add_argument("--frames", type=int, default=200, help="number of frames, 1..100000 (default 200)")
    e.add_argument("--backend", default="classical", help="detector backend (default classical)")
    e.add_argument("--altitude", type=float, default=50.0, help="metres above ground, 5..300 (default 50)")
    e.add_argument("--image-size", type=int, default=512, help="frame side in pixels, 64..2048 (default 512)")
    e.add_argument("--labels", default="", help="';'-separated labels (default: every class)")
    e.add_argument("--batch", type=int, default=1, help="frames per detect call, 1..64 (default 1)")
    e.add_argument(
        "--light",
        default="none",
        help="','-separated re-lightings of the rendered frames before detection, one row each: none, "
        "exposure-0.5, exposure-0.7, warm-sun, cool-sky, haze, or all (default none)",
    )
    e.add_argument(
        "--light-norm",
        choices=("on", "off"),
        default="on",
        help="classical backend: the per-frame white balance and exposure of the canvas (default on; off to "
        "measure without it)",
    )
    e.add_argument(
        "--json", nargs="?", const="-", metavar="OUT", help="the report as JSON, on stdout or (given OUT) in that file"
    )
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
    if not 1 <= args.blocks <= 16:
        raise InvalidInput(f"--blocks must be in 1..16, got {args.blocks}")
    if not args.styles:
        if not args.world:
            raise InvalidInput("give --world (or --styles with --seed or one --world per style)")
        if not args.world[-1].is_dir():  # without --styles the last --world counts
            raise InvalidInput(f"--world {args.world[-1]} is not a directory")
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
    from services.perception.tools.relight import parse_lights
    from shared.settings import PerceptionWorkerSettings

    lights = parse_lights(args.light)

    try:
        settings = PerceptionWorkerSettings(backend=args.backend)
    except ValidationError as exc:
        raise ConfigError(f"bad worker setting: {exc.errors()[0]['msg']}") from None
    detector = create_detector(settings)
    _set_light_norm(detector, args.light_norm == "on")
    detector.warmup()
    labels = [s.strip() for s in args.labels.split(";") if s.strip()]
    if not args.styles:
        rows = _one_world(args, args.world[-1], split, detector, labels, lights)
        if len(rows) == 1:
            _emit(args, rows[0], _table(rows[0]))
        else:
            report = {"seed": None, "family": None, "backend": args.backend, "styles": rows}
            _emit(args, report, _style_table(report))
        return 0
    styles = [s.strip() for s in args.styles.split(",") if s.strip()]
    with tempfile.TemporaryDirectory(prefix="geonav-eval-") as tmp:
        from services.perception.tools.style_worlds import style_worlds

        worlds = style_worlds(
            styles,
            args.world,
            seed=args.seed,
            family=args.family,
            blocks=args.blocks,
            size_m=args.size_m,
            work=args.work or Path(tmp),
        )
        rows = [
            {"style": w.style, "held_out": w.held_out, **row}
            for w in worlds
            for row in _one_world(args, w.world, split, detector, labels, lights)
        ]
    report = {"seed": args.seed, "family": args.family, "backend": args.backend, "styles": rows}
    _emit(args, report, _style_table(report))
    return 0


def _set_light_norm(detector: Any, on: bool) -> None:
    """Switch the classical backend's light normalisation (the A/B of ``--light-norm``)."""
    from services.perception.backends.exposure import LightParams

    params = getattr(detector, "light", None)
    if not isinstance(params, LightParams):
        if on:
            return  # a backend without one: nothing to switch
        raise InvalidInput(f"--light-norm off: backend {type(detector).__name__} has no light normalisation")
    detector.light = dataclasses.replace(params, enabled=on)


def _one_world(
    args: argparse.Namespace, world: Path, split: Any, detector: Any, labels: list[str], lights: list[Any]
) -> list[dict[str, Any]]:
    """One row per light; the frames are rendered once, so the rows differ by the light alone."""
    from services.perception.evaluation import evaluate
    from services.perception.tools.sim_frames import eval_frames

    rendered = (
        (f.frame, f.header, f.truth)
        for f in eval_frames(world, split=split, frames=args.frames, altitude=args.altitude, image_size=args.image_size)
    )
    frames: Iterable[tuple[Any, Any, Any]] = rendered if len(lights) == 1 else list(rendered)
    rows = []
    for light in lights:
        relit = light.transform()
        board = evaluate(((relit(f), h, t) for f, h, t in frames), detector, labels, batch=args.batch)
        rows.append(
            {
                "world": str(world),
                "split": split.value if split else "all",
                "backend": args.backend,
                "light": light.name,
                "light_norm": args.light_norm,
                "altitude_m": args.altitude,
                "image_size": args.image_size,
                **board.summary(),
            }
        )
    return rows


def _emit(args: argparse.Namespace, report: dict[str, Any], table: str) -> None:
    """The table on stdout; with --json the JSON instead (--json OUT: the table, and the JSON in OUT)."""
    if args.json is None:
        print(table)
    elif args.json == "-":
        print(json.dumps(report, indent=2))
    else:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        print(table)


def _fmt(v: Any) -> str:
    return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))


def _table(report: dict[str, Any]) -> str:
    lines = [
        f"{report['backend']} on {report['world']} ({report['split']}), {report['frames']} frames at "
        f"{report['altitude_m']:g} m, {report['image_size']}²: {_fmt(report['frames_per_s'])} frames/s "
        f"({_fmt(report['frames_per_s_cpu'])} per CPU second)",
        f"{'class':<16}{'tp':>6}{'fp':>6}{'fn':>6}{'precision':>11}{'recall':>8}{'colour':>8}{'top-3':>8}"
        f"{'med m':>8}{'p90 m':>8}",
    ]
    classes = report["classes"]
    for name in [c for c in CLASS_ORDER if c in classes] + [c for c in classes if c not in CLASS_ORDER]:
        s = classes[name]
        lines.append(
            f"{name:<16}{s['tp']:>6}{s['fp']:>6}{s['fn']:>6}{_fmt(s['precision']):>11}{_fmt(s['recall']):>8}"
            f"{_fmt(s['color_accuracy']):>8}{_fmt(s['color_top3']):>8}{_fmt(s['median_error_m']):>8}"
            f"{_fmt(s['p90_error_m']):>8}"
        )
    return "\n".join(lines)


#: (column, class, field) of the per-style table
_STYLE_COLUMNS = (
    ("car P", "car", "precision"),
    ("car R", "car", "recall"),
    ("car c1", "car", "color_accuracy"),
    ("car c3", "car", "color_top3"),
    ("car m", "car", "median_error_m"),
    ("van P", "van_truck", "precision"),
    ("van R", "van_truck", "recall"),
    ("bld P", "building", "precision"),
    ("bld R", "building", "recall"),
    ("roof c1", "building", "color_accuracy"),
    ("roof c3", "building", "color_top3"),
    ("road R", "road", "recall"),
    ("tree R", "tree_vegetation", "recall"),
)


def _style_table(report: dict[str, Any]) -> str:
    """One row per style; the held-out style is marked (no tuning may look at it)."""
    head = f"{'style':<20}{'light':<20}{'frames':>7}{'fps cpu':>9}" + "".join(f"{c:>8}" for c, _, _ in _STYLE_COLUMNS)
    lines = [f"{report['backend']} per render style (seed {report['seed']}, family {report['family']})", head]
    for row in report["styles"]:
        name = str(row.get("style", "-")) + (" (held-out)" if row.get("held_out") else "")
        light = f"{row['light']}" + ("" if row["light_norm"] == "on" else " (raw)")
        cells = "".join(f"{_fmt(row['classes'].get(c, {}).get(k)):>8}" for _, c, k in _STYLE_COLUMNS)
        lines.append(f"{name:<20}{light:<20}{row['frames']:>7}{_fmt(row['frames_per_s_cpu']):>9}{cells}")
    return "\n".join(lines)
