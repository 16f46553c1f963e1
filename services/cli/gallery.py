"""``geonav world gallery``: every layout family × render style at 50 m and 100 m, as one PNG."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from shared.errors import InvalidInput


def register(ws: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    g = ws.add_parser(
        "gallery",
        help="render the same spot in every family × style at 50 m and 100 m as one PNG",
        description="Lay out one block per family, paint it in every style, and write the camera's view of "
        "one place at each altitude side by side (DIR/gallery.png). The held-out combination is marked.",
    )
    g.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    g.add_argument("--seed", type=int, default=5, help="random seed (default 5)")
    g.add_argument("--families", default="grid,suburban,mixed", help="comma-separated families (default all)")
    g.add_argument("--styles", default="classic,summer,overcast,dusk", help="comma-separated styles (default all)")
    g.add_argument("--tile", type=int, default=320, help="tile side in pixels, 96..1024 (default 320)")
    g.set_defaults(handler=_gallery)


def _names(raw: str, what: str) -> list[str]:
    names = [n.strip() for n in raw.split(",") if n.strip()]
    if not names:
        raise InvalidInput(f"--{what} names nothing")
    return names


def _gallery(args: argparse.Namespace) -> int:
    import cv2

    from services.simulator.synth.gallery import gallery_sheet

    if args.seed < 0:
        raise InvalidInput(f"--seed must be ≥ 0, got {args.seed}")
    if not 96 <= args.tile <= 1024:
        raise InvalidInput(f"--tile must be in 96..1024, got {args.tile}")
    families, styles = _names(args.families, "families"), _names(args.styles, "styles")
    t0 = time.perf_counter()
    print(f"geonav world gallery: {len(families)} families × {len(styles)} styles", file=sys.stderr, flush=True)
    sheet = gallery_sheet(args.seed, families, styles, tile_px=args.tile)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "gallery.png"
    tmp = path.with_suffix(".tmp.png")
    if not cv2.imwrite(str(tmp), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR)):
        raise InvalidInput(f"could not write {path}")
    tmp.replace(path)
    print(f"wrote {path} ({sheet.shape[1]}×{sheet.shape[0]}) in {time.perf_counter() - t0:.1f} s")
    return 0
