"""``cable-mj train METHOD``: one subcommand per learning method, each defined by its module's
``add_train_parser(train_subparsers)``."""

from __future__ import annotations

from cable_mj import qlearning

METHOD_MODULES = [qlearning]


def register(sub) -> None:
    p = sub.add_parser("train", help="train a learned controller")
    methods = p.add_subparsers(dest="method", required=True, metavar="METHOD")
    for module in METHOD_MODULES:
        module.add_train_parser(methods)
