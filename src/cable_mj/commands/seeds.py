"""``cable-mj seeds``: one recipe's controller files, one per training seed, on the ladder, with the
statistics over seeds (:mod:`cable_mj.reports.seeds`); markdown on stdout, the cells as JSON with
``--json``."""

from __future__ import annotations

from pathlib import Path

from cable_mj.commands.options import BACKEND_NAMES, set_numba_threads
from cable_mj.envs.tasks import LADDER
from cable_mj.errors import CableMJError
from cable_mj.io.outputs import OutputFile, claim, show


def register(sub) -> None:
    p = sub.add_parser(
        "seeds",
        help="one recipe's files (one per training seed) on the ladder: each seed's successes and arrival "
        "over the oracle's, the IQMs over seeds with bootstrap intervals, the seeds holding each cell",
    )
    p.add_argument("method", help="the method the files are for (one of `cable-mj methods` with controller files)")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE", help="controller files, one per seed")
    p.add_argument("--levels", nargs="+", default=list(LADDER), choices=list(LADDER))
    p.add_argument("--robots", nargs="+", type=int, default=[3, 5])
    p.add_argument("--backend", choices=BACKEND_NAMES, default="twin")
    p.add_argument("--count", type=int, default=None, help="test episodes per cell (default: all 100)")
    p.add_argument("--json", default=None, help="write the per-file cells and the statistics here")
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    if args.count is not None and args.count < 1:
        raise CableMJError(f"--count must be >= 1, got {args.count}")
    if any(n < 3 for n in args.robots):
        raise CableMJError("every team size must be >= 3")
    missing = [f for f in args.files if not f.is_file()]
    if missing:
        raise CableMJError(f"controller file not found: {show(missing[0])}")
    if len(set(args.files)) < len(args.files):
        raise CableMJError("each file may be given once (one per seed)")
    out = OutputFile(args.json, "--json output") if args.json else None
    from cable_mj import methods  # the registry and numba: after the checks
    from cable_mj.reports import seeds
    from cable_mj.reports.parts import command_line

    if args.method not in methods.registry() or not methods.get(args.method).takes_file:
        raise CableMJError(f"unknown method {args.method!r} or one without controller files")
    set_numba_threads(1)
    with claim(out):
        rows = seeds.score(args.method, args.files, args.levels, args.robots, args.backend, args.count)
        result = seeds.summary(rows)
        print(seeds.markdown(args.method, result))
        if out is not None:
            document = {"command": command_line(args.argv), "rows": rows, **result}
            out.write_text(json.dumps(document, indent=1) + "\n")
    return 0
