"""``cable-mj train METHOD``: one subcommand per learning method, each registered by the
method's own module through ``add_train_parser(subparsers)``."""

from __future__ import annotations

import importlib

#: Modules that define ``add_train_parser(sub)`` for one ``train`` subcommand each.
TRAIN_MODULES = [
    "cable_mj.gfs",
    "cable_mj.qlearning",
]


def register(sub) -> None:
    p = sub.add_parser("train", help="train a learned controller")
    methods = p.add_subparsers(dest="method", required=True, metavar="METHOD")
    for name in TRAIN_MODULES:
        importlib.import_module(name).add_train_parser(methods)
