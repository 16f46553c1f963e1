"""``--family/--style/--voice``: the world combination flags every command that generates a world shares."""

from __future__ import annotations

import argparse

from services.simulator.synth.combos import HELD_OUT, Combination


def add_combination_args(p: argparse.ArgumentParser) -> None:
    held = f"held-out: {HELD_OUT.label}"
    p.add_argument("--family", default="grid", help=f"layout family: grid, suburban, mixed (default grid; {held})")
    p.add_argument("--style", default="classic", help="render style: classic, summer, overcast, dusk (default classic)")
    p.add_argument("--voice", default="plain", help="annotator voice: plain, local, guide, rambler (default plain)")


def combination_of(args: argparse.Namespace) -> Combination:
    """The combination the flags name, or a one-line :class:`InvalidInput` naming the unknown part."""
    return Combination(args.family, args.style, args.voice).validated()
