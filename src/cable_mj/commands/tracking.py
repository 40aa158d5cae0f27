"""``cable-mj tracking``: the methods on the ``track`` task's standard test paths (a moving
target; :mod:`cable_mj.reports.tracking`), the table and one video per method."""

from __future__ import annotations

from pathlib import Path

from cable_mj.reports.parts import command_line


def register(sub) -> None:
    p = sub.add_parser("tracking", help="the methods on moving targets (task track): errors, time inside, videos")
    p.add_argument(
        "--methods", nargs="+", default=None, help="methods (default: those of cable_mj.reports.tracking.METHODS)"
    )
    p.add_argument("--robots", type=int, nargs="+", default=[3, 5])
    p.add_argument("--n-test", type=int, default=100, help="standard test paths per team")
    p.add_argument("--backend", choices=("twin", "mujoco"), default="twin")
    p.add_argument(
        "--videos",
        type=int,
        default=5,
        metavar="N",
        help="film every method at this team size on test path --video-path (0: no videos)",
    )
    p.add_argument("--video-path", type=int, default=0, help="which standard test path the videos show")
    p.add_argument("--out", type=Path, required=True, help="folder for track.md, track.json and the videos")
    p.set_defaults(func=run)


def run(args) -> int:
    from cable_mj.reports.tracking import METHODS, report

    report(
        args.methods or list(METHODS),
        args.robots,
        args.n_test,
        args.backend,
        args.videos,
        args.video_path,
        args.out,
        command_line(args.argv),
    )
    return 0
