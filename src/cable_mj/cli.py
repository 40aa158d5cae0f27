"""``cable-mj``: MuJoCo models, controllers and the study of N robots steering one object by cables.

Each subcommand lives in its own module under :mod:`cable_mj.commands`, listed in ``COMMANDS``,
and exposes ``register(subparsers)``. Bad input (an option, a value, a path) exits with status
2 and one line that names the problem; so does a usage error.
"""

from __future__ import annotations

import argparse
import sys

from cable_mj.commands import crosscheck, evaluate, models, render, show, study, sweep, train, view
from cable_mj.errors import CableMJError

#: The subcommand modules, in the order ``--help`` lists them.
COMMANDS = (models, crosscheck, render, evaluate, train, sweep, show, study, view)


class Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (argparse prints the whole usage block otherwise)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="cable-mj", description=__doc__.split("\n\n")[0].strip("`: ").split(": ", 1)[1])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # recorded by commands that write results
    try:
        return int(args.func(args) or 0)
    except CableMJError as err:
        print(f"cable-mj {args.command}: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cable-mj {args.command}: interrupted; outputs are as they were before this run "
              "(a training run continues with --resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
