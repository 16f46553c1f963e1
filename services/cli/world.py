"""``geonav world generate|show|verify``: synthetic cities in the CityNav layout, and checks of datasets."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from services.cli import gallery
from services.cli.combos import add_combination_args, combination_of
from shared.errors import ConfigError, InvalidInput


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("world", help="generate, show and verify datasets in the CityNav layout")
    ws = p.add_subparsers(dest="world_command", metavar="SUBCOMMAND", required=True)

    g = ws.add_parser(
        "generate",
        help="write a synthetic city (CityNav layout; same seed → same bytes)",
        description="Generate UK-style city blocks with named landmarks, rendered orthophotos, ground-truth "
        "objects, checked descriptions and episodes, written in the CityNav file layout.",
    )
    g.add_argument("--seed", type=int, required=True, help="random seed (≥ 0)")
    g.add_argument("--out", type=Path, required=True, help="output directory (must not exist or be empty)")
    g.add_argument("--blocks", type=int, default=4, help="number of blocks (maps), 1..64 (default 4)")
    g.add_argument("--size-m", type=float, default=400.0, help="block side in metres, 120..1000 (default 400)")
    g.add_argument("--mpp", type=float, default=0.2, help="orthophoto metres per pixel, 0.05..1 (default 0.2)")
    g.add_argument("--sizes", type=Path, help="CityRefer bbox_size.csv (default: the table shipped with the generator)")
    g.add_argument("--builtin-sizes", action="store_true", help="use the built-in size distributions")
    add_combination_args(g)
    g.add_argument("--force", action="store_true", help="replace an existing output directory")
    g.add_argument("--json", action="store_true", help="print the summary as JSON")
    g.set_defaults(handler=_generate)

    gallery.register(ws)

    s = ws.add_parser("show", help="render a map's orthophoto with landmark outlines and names")
    s.add_argument("dir", type=Path, help="dataset directory (CityNav layout)")
    s.add_argument("--map", dest="map_name", required=True, help="map name, e.g. synthetic_block_0")
    s.add_argument("--out", type=Path, required=True, help="output PNG file")
    s.add_argument("--max-size", type=int, default=2000, help="longest side of the picture in pixels")
    s.set_defaults(handler=_show)

    v = ws.add_parser(
        "verify",
        help="validate a dataset and check SHA-256 against the CityNav inventory",
        description="Load every file and field, decode every orthophoto, re-check synthetic descriptions, "
        "and compare SHA-256 with the official inventory for the files it lists.",
    )
    v.add_argument("dir", type=Path, help="dataset directory (CityNav layout)")
    v.add_argument(
        "--inventory", type=Path, help="citynav_official_inputs_inventory.json (default: ../shared/realdata)"
    )
    v.add_argument("--json", action="store_true", help="print the report as JSON")
    v.set_defaults(handler=_verify)


def _progress(msg: str) -> None:
    print(f"geonav world generate: {msg}", file=sys.stderr, flush=True)


def _generate(args: argparse.Namespace) -> int:
    from services.simulator.datasets.writer import write_dataset
    from services.simulator.synth.generate import SyntheticDataset
    from shared.schemas.vocab import Split

    out: Path = args.out
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not args.force:
        raise ConfigError(f"{out} exists and is not empty (use --force to replace it)")
    if args.sizes is not None and not args.sizes.is_file():
        raise InvalidInput(f"--sizes {args.sizes} is not a file")
    sizes: Path | str | None = None if args.builtin_sizes else (args.sizes or "auto")
    t0 = time.perf_counter()
    ds = SyntheticDataset(
        seed=args.seed,
        blocks=args.blocks,
        size_m=args.size_m,
        mpp=args.mpp,
        sizes_path=sizes,
        progress=_progress,
        combo=combination_of(args),
    )
    write_dataset(ds, out, force=args.force, progress=_progress)
    elapsed = time.perf_counter() - t0
    episodes = {sp.value: len(ds.episodes(split=sp)) for sp in Split}
    summary = {
        "out": str(out),
        "maps": ds.map_names(),
        "combination": ds.combo.label,
        "held_out": ds.combo.held_out,
        "episodes": episodes,
        "sizes_source": ds.sizes.source,
        "seconds": round(elapsed, 2),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        eps = ", ".join(f"{k} {v}" for k, v in episodes.items())
        print(f"wrote {len(ds.map_names())} maps to {out} in {elapsed:.1f} s (episodes: {eps})")
    return 0


def _show(args: argparse.Namespace) -> int:
    import cv2

    from services.simulator.datasets.citynav import CityNavDataset
    from services.simulator.inspection import map_picture

    if not args.dir.is_dir():
        raise InvalidInput(f"{args.dir} is not a directory")
    if args.out.suffix.lower() != ".png":
        raise InvalidInput(f"--out must be a .png file, got {args.out.name}")
    if not 100 <= args.max_size <= 20000:
        raise InvalidInput("--max-size must be in 100..20000")
    ds = CityNavDataset(args.dir)
    if args.map_name not in ds.map_names():
        known = ", ".join(ds.map_names()) or "none"
        raise InvalidInput(f"no map {args.map_name!r} in {args.dir} (maps: {known})")
    img = map_picture(ds.world(args.map_name), args.max_size)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), img):
        raise InvalidInput(f"could not write {args.out}")
    print(f"wrote {args.out} ({img.shape[1]}×{img.shape[0]}, {len(ds.world(args.map_name).landmarks)} landmarks)")
    return 0


def _verify(args: argparse.Namespace) -> int:
    from services.simulator.inspection import default_inventory, verify

    if not args.dir.is_dir():
        raise InvalidInput(f"{args.dir} is not a directory")
    if args.inventory is not None and not args.inventory.is_file():
        raise InvalidInput(f"--inventory {args.inventory} is not a file")
    report = verify(args.dir, args.inventory or default_inventory())
    if args.json:
        print(json.dumps(report, indent=2))
        return 0 if report["ok"] else 1
    if "maps" in report:
        print(f"loaded {report['maps']} maps, {report['episodes']} episodes: every file and field valid")
        print(
            f"descriptions re-checked against the ground truth: {report['descriptions_checked']} "
            f"({report['descriptions_ambiguous']} ambiguous)"
        )
    if report.get("checksums_note"):
        print(report["checksums_note"])
    for row in report.get("checksums", []):
        extra = f" ({row['why']})" if "why" in row else ""
        print(f"sha256 {row['status']:>8}: {row['file']}{extra}")
    for p in report["problems"]:
        print(f"problem: {p}", file=sys.stderr)
    print("verify: OK" if report["ok"] else f"verify: FAILED ({len(report['problems'])} problems)")
    return 0 if report["ok"] else 1
