"""``cable-mj physics-map``: where in reach-random's ranges each method fails
(:mod:`cable_mj.reports.physics_map`): strict successes and arrival on a grid of object mass x
motor speed, on the twin, into ``physics_map.md``, ``physics_map.json`` and one figure per team."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from cable_mj.errors import CableMJError


def register(sub) -> None:
    p = sub.add_parser(
        "physics-map",
        help="where in reach-random's ranges each method fails: successes on a grid of mass x motor speed (twin)",
    )
    p.add_argument("--out", type=Path, required=True, help="folder for physics_map.md / .json and the figures")
    p.add_argument("--robots", type=int, nargs="+", default=[5], metavar="N", help="team sizes (default 5)")
    p.add_argument("--points", type=int, default=6, help="grid points per axis (default 6)")
    p.add_argument("--targets", type=int, default=20, help="test targets per cell (default 20)")
    p.add_argument("--methods", nargs="+", metavar="ROW", help="ladder rows (default: every row but the bound)")
    p.set_defaults(func=run)


def run(args) -> int:
    if not 2 <= args.points <= 20:
        raise CableMJError(f"--points must lie in 2..20, got {args.points}")
    if not 1 <= args.targets <= 100:
        raise CableMJError(f"--targets must lie in 1..100 (the test targets), got {args.targets}")
    if any(n < 3 for n in args.robots):
        raise CableMJError("every team size must be >= 3")
    from cable_mj.reports import ladder, physics_map  # numba and the controllers: after the checks
    from cable_mj.reports.parts import command_line, publish

    for row in args.methods or ():
        ladder.parse_row(row)
    start = time.perf_counter()
    maps = physics_map.physics_map(args.methods, tuple(args.robots), args.points, args.targets)
    args.out.mkdir(parents=True, exist_ok=True)
    for n in args.robots:
        physics_map.figure(maps, n).savefig(args.out / f"fig_physics_map_n{n}.png", dpi=80)
    command = command_line(args.argv)
    text = "\n".join([f"Regenerate with `{command}` (twin).", "", physics_map.table(maps)]) + "\n"
    publish(args.out, "physics_map", command, text, maps)
    print(f"{time.perf_counter() - start:.1f} s", file=sys.stderr)
    return 0
