"""``geonav``: one console script, subcommands from small modules.

Each command module exposes ``register(subparsers)``; heavy imports happen inside the handlers so
``geonav --help`` stays instant. Errors from the :mod:`shared.errors` tree print one line and exit 1;
argparse usage errors exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
from collections.abc import Sequence

from shared.errors import GeoNavError

#: Command modules in help order; a module listed here that does not exist yet is skipped.
COMMAND_MODULES = (
    "services.cli.serve",
    "services.cli.stack",
    "services.cli.run",
    "services.cli.world",
    "services.cli.parse",
    "services.cli.perception",
    "services.cli.bench",
)


class CliError(GeoNavError):
    """A command that cannot go on; the message is the one line the user sees."""

    code = "cli_error"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="geonav",
        description="GeoNav: language-goal aerial navigation as a microservice stack.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        if importlib.util.find_spec(name) is None:
            continue
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.handler(args)
    except GeoNavError as exc:
        print(f"geonav {args.command}: error: {exc.message}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"geonav {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":
    raise SystemExit(main())
