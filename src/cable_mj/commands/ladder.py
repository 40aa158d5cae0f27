"""``cable-mj ladder``: every method on every level of the difficulty ladder and team, on each
level's standard test episodes (:mod:`cable_mj.reports.ladder`); markdown on stdout, the rows as
JSON with ``--json``."""

from __future__ import annotations

from cable_mj.commands.options import BACKEND_NAMES, set_numba_threads
from cable_mj.envs.tasks import LADDER
from cable_mj.errors import CableMJError
from cable_mj.io.outputs import OutputFile, claim


def register(sub) -> None:
    p = sub.add_parser(
        "ladder",
        help="every method on every level of the difficulty ladder (strict success, "
        "arrival against the oracle, effort)",
    )
    p.add_argument(
        "--methods",
        nargs="+",
        default=None,
        metavar="ROW",
        help="rows: methods or METHOD@TASK (default: every method, then METHOD@reach-random for each "
        "learned method shipped for reach-random, then the oracle)",
    )
    p.add_argument("--levels", nargs="+", default=list(LADDER), choices=list(LADDER))
    p.add_argument("--robots", nargs="+", type=int, default=[3, 5])
    p.add_argument("--backend", choices=BACKEND_NAMES, default="twin")
    p.add_argument("--count", type=int, default=None, help="test episodes per cell (default: all 100)")
    p.add_argument("--threads", type=int, default=1, help="numba threads (default 1)")
    p.add_argument("--json", default=None, help="write the rows here")
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    if args.count is not None and args.count < 1:
        raise CableMJError(f"--count must be >= 1, got {args.count}")
    out = OutputFile(args.json, "--json output") if args.json else None
    from cable_mj.reports.ladder import arrival_ratios, default_rows, ladder, markdown, parse_row  # numba: after

    methods = args.methods or list(default_rows(tuple(args.robots)))
    for row in methods:
        parse_row(row)
    set_numba_threads(args.threads)
    with claim(out):
        rows = ladder(methods, args.levels, args.robots, args.backend, args.count, args.threads)
        print(markdown(rows))
        if out is not None:
            out.write_text(json.dumps(arrival_ratios(rows), indent=1) + "\n")
    return 0
