"""``cable-mj``: the project's one command line. Each subcommand lives in its own module and
is listed here and exposes ``register(subparsers)``; bad input exits 2 with a one-line message."""

from __future__ import annotations

import argparse
import importlib
import sys

from cable_mj.errors import CableMJError

#: module that defines ``register(subparsers)`` for each group of subcommands.
COMMAND_MODULES = [
    "cable_mj.commands.models",
    "cable_mj.commands.crosscheck",
    "cable_mj.commands.render",
    "cable_mj.commands.evaluate",
    "cable_mj.commands.train",
    "cable_mj.commands.show",
    "cable_mj.commands.study",
    "cable_mj.commands.view",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cable-mj", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CableMJError as err:
        print(f"cable-mj {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
