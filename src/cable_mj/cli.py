"""``cable-mj``: MuJoCo models, controllers and the study of N robots steering one object by cables.

Each subcommand lives in its own module under :mod:`cable_mj.commands`, listed in ``COMMANDS``,
and exposes ``register(subparsers)``. Only the module of the command given is imported (``train``
loads torch, ``render`` matplotlib), so a command starts, and a bad path fails, without the
others' imports; ``--help`` alone imports them all. Bad input (an option, a value, a path)
exits with status 2 and one line that names the problem; so does a usage error.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from cable_mj.errors import CableMJError

#: Command name -> the module under cable_mj.commands that registers it, in ``--help`` order.
COMMANDS = {
    "build-models": "models",
    "crosscheck": "crosscheck",
    "render": "render",
    "evaluate": "evaluate",
    "train": "train",
    "sweep": "sweep",
    "sweep-report": "sweep",
    "show": "show",
    "study": "study",
    "ladder": "ladder",
    "seeds": "seeds",
    "tracking": "tracking",
    "scale": "scale",
    "faults": "faults",
    "physics-map": "physics_map",
    "methods": "methods",
    "view": "view",
}


class Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (argparse prints the whole usage block otherwise)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of ``command`` alone (a name of ``COMMANDS``), or of every command."""
    parser = Parser(prog="cable-mj", description=__doc__.split("\n\n")[0].strip("`: ").split(": ", 1)[1])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    modules = [COMMANDS[command]] if command in COMMANDS else dict.fromkeys(COMMANDS.values())
    for module in modules:
        importlib.import_module(f"cable_mj.commands.{module}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(argv[0] if argv else None).parse_args(argv)
    args.argv = argv  # recorded by commands that write results
    try:
        return int(args.func(args) or 0)
    except CableMJError as err:
        print(f"cable-mj {args.command}: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"cable-mj {args.command}: interrupted; outputs are as they were before this run "
            "(a training run continues with --resume)",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
