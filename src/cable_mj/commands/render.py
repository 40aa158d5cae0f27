"""``cable-mj render``: a video and a Fig. 8/9-style PNG of one episode, headless."""

from __future__ import annotations

import time
from pathlib import Path

from cable_mj.errors import CableMJError
from cable_mj.methods import METHODS, load_policy
from cable_mj.params import CableParams
from cable_mj.plots import episode_figure
from cable_mj.render import CAMERAS, render_video, simulate


def register(sub) -> None:
    p = sub.add_parser("render", help="render one episode to an mp4 and a PNG of path, distance and voltages")
    p.add_argument("--robots", type=int, default=3, help="team size N >= 3 (default 3)")
    p.add_argument("--method", default="baseline", help=f"team policy, one of {list(METHODS)} (default baseline)")
    p.add_argument("--controller", type=Path, default=None, help="controller file (default: the shipped one)")
    p.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"), required=True, help="target, m")
    p.add_argument("--out", type=Path, required=True, help="video path, .mp4 (the PNG goes next to it)")
    p.add_argument("--camera", choices=CAMERAS, default="top")
    p.add_argument("--fps", type=int, default=30)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--seconds", type=float, default=None, help="episode length, s (default: the 20 s episode)")
    p.set_defaults(func=run)


def check_video_args(args) -> None:
    """One-line errors for options ffmpeg would reject with a page of output."""
    if args.out.suffix != ".mp4":
        raise CableMJError(f"--out must end in .mp4, got {args.out}")
    if not 1 <= args.fps <= 240:
        raise CableMJError(f"--fps must lie in [1, 240], got {args.fps}")
    for name in ("width", "height"):
        value = getattr(args, name)
        if not (16 <= value <= 4096 and value % 2 == 0):
            raise CableMJError(f"--{name} must be an even number of pixels in [16, 4096], got {value}")


def run(args) -> int:
    check_video_args(args)
    params = CableParams(n_robots=args.robots) if args.seconds is None else \
        CableParams(n_robots=args.robots, episode_s=args.seconds)
    policy = load_policy(args.method, params, args.controller)
    start = time.perf_counter()
    traj = simulate(params, policy, args.target)
    frames = render_video(params, traj, args.out, camera=args.camera, fps=args.fps, width=args.width,
                          height=args.height, method=args.method)
    png = args.out.with_suffix(".png")
    episode_figure([traj], [args.method], params).savefig(png, dpi=120)
    ending = f"cable broke at {traj['break_time']:.3f} s" if traj["break_time"] == traj["break_time"] else \
        f"final distance {100 * traj['dist'][-1]:.2f} cm"
    print(f"wrote {args.out} ({frames} frames) and {png} in {time.perf_counter() - start:.1f} s; {ending}")
    return 0
