"""``cable-mj faults``: the fault scorecard alone (:mod:`cable_mj.reports.faults`): every decentralised
method under each mid-episode perturbation and the mixed-team matrix, on the twin, into
``faults.md`` and ``faults.json``."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from cable_mj.envs.perturbations import FAULT_SEED
from cable_mj.errors import CableMJError


def register(sub) -> None:
    p = sub.add_parser(
        "faults",
        help="the fault scorecard: every decentralised method under mid-episode perturbations, and mixed teams (twin)",
    )
    p.add_argument("--out", type=Path, required=True, help="folder for faults.md and faults.json")
    p.add_argument("--episodes", type=int, default=100, metavar="K", help="test episodes per cell (default 100)")
    p.add_argument("--teams", type=int, nargs="+", default=[3, 5], metavar="N", help="team sizes (default 3 5)")
    p.add_argument("--seed", type=int, default=FAULT_SEED, help=f"seed of the fault draws (default {FAULT_SEED})")
    p.set_defaults(func=run)


def run(args) -> int:
    if not 1 <= args.episodes <= 100:
        raise CableMJError(f"--episodes must lie in 1..100 (the test targets), got {args.episodes}")
    if args.seed < 0 or any(n < 3 for n in args.teams):
        raise CableMJError("--seed must be >= 0 and every team size >= 3")
    from cable_mj.reports import faults  # numba and the controllers: after the checks
    from cable_mj.reports.parts import command_line, publish

    start = time.perf_counter()
    card = faults.scorecard(tuple(args.teams), n_test=args.episodes, seed=args.seed)
    matrix = faults.mixed_matrix(n_test=args.episodes)
    command = command_line(args.argv)
    text = (
        "\n".join([f"Regenerate with `{command}` (twin).", "", faults.tables(card, matrix), *faults.why_list()]) + "\n"
    )
    args.out.mkdir(parents=True, exist_ok=True)
    publish(args.out, "faults", command, text, card + matrix)
    print(f"{time.perf_counter() - start:.1f} s", file=sys.stderr)
    return 0
