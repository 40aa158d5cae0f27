"""``cable-mj scale``: the shared controllers on regular teams up to 100 robots and on irregular
layouts (:mod:`cable_mj.reports.scale`)."""

from __future__ import annotations

from pathlib import Path

from cable_mj.reports.parts import command_line


def register(sub) -> None:
    p = sub.add_parser("scale", help="shared controllers on large and irregular teams")
    p.add_argument(
        "--methods",
        nargs="+",
        default=["gfs-shared", "ppo-shared"],
        help="shared controllers (a per-team method works at its shipped team sizes)",
    )
    p.add_argument("--regular", type=int, nargs="*", default=[3, 5, 10, 25, 50, 100], help="regular team sizes")
    p.add_argument("--irregular", type=int, nargs="*", default=[3, 5, 8], help="irregular team sizes")
    p.add_argument("--backend", choices=("mujoco", "twin"), default="mujoco")
    p.add_argument("--n-test", type=int, default=100, help="test targets (and layouts) per team")
    p.add_argument("--out", type=Path, required=True, help="folder for scale.md and scale.json")
    p.set_defaults(func=run)


def run(args) -> int:
    from cable_mj.reports.scale import report

    report(args.methods, args.regular, args.irregular, args.backend, args.n_test, args.out, command_line(args.argv))
    return 0
