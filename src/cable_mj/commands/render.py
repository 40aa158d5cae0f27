"""``cable-mj render``: a video and a Fig. 8/9-style PNG of one episode, headless."""

from __future__ import annotations

import argparse
import io
import json
import time
from pathlib import Path

from cable_mj.commands.options import add_set_option, params_from_args
from cable_mj.envs.target_sets import check_targets
from cable_mj.errors import CableMJError
from cable_mj.gl import check_rendering
from cable_mj.io.outputs import OutputFile, claim, show
from cable_mj.methods import load_policy
from cable_mj.methods.training import params_record


def register(sub) -> None:
    p = sub.add_parser(
        "render",
        help="render one episode to an mp4 and a PNG of path, distance and voltages",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--robots", type=int, default=3, help="team size N >= 3")
    p.add_argument(
        "--method", default="baseline", help="team policy: a method of `cable-mj methods` (default: baseline)"
    )
    p.add_argument("--controller", type=Path, default=None, help="controller file (if not given: the shipped one)")
    p.add_argument(
        "--target", type=float, nargs=2, metavar=("X", "Y"), required=True, default=argparse.SUPPRESS, help="target, m"
    )
    p.add_argument(
        "--out", type=Path, required=True, default=argparse.SUPPRESS, help="video path, .mp4 (the PNG goes next to it)"
    )
    p.add_argument("--camera", default="top", help="camera of the model: top or perspective")
    p.add_argument("--fps", type=int, default=30, help="video frames per second")
    p.add_argument("--width", type=int, default=640, help="video width, pixels")
    p.add_argument("--height", type=int, default=480, help="video height, pixels")
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="episode length, s (if not given: the 20 s episode); a shorter one also shortens hold_s to it",
    )
    add_set_option(p)
    p.set_defaults(func=run)


def check_video_args(args) -> None:
    """One-line errors for options ffmpeg would reject with a page of output."""
    if not 1 <= args.fps <= 240:
        raise CableMJError(f"--fps must lie in [1, 240], got {args.fps}")
    for name in ("width", "height"):
        value = getattr(args, name)
        if not (16 <= value <= 4096 and value % 2 == 0):
            raise CableMJError(f"--{name} must be an even number of pixels in [16, 4096], got {value}")


def run(args) -> int:
    video = OutputFile(args.out, "--out video", suffix=".mp4")
    png = OutputFile(video.path.with_suffix(".png"), "figure")
    from cable_mj.reports.plots import episode_figure  # matplotlib, MuJoCo and numba: after the path checks
    from cable_mj.reports.render import CAMERAS, render_video, simulate

    if args.camera not in CAMERAS:
        raise CableMJError(f"--camera must be one of {', '.join(CAMERAS)}, got {args.camera!r}")
    check_video_args(args)
    params = params_from_args(args.robots, args.set)
    params = params if args.seconds is None else params.with_episode(args.seconds)
    target = check_targets(params, args.target)[0]
    policy = load_policy(args.method, params, args.controller)
    check_rendering()
    with claim(video, png):
        start = time.perf_counter()
        traj = simulate(params, policy, target)
        ending = (
            f"cable broke at {traj['break_time']:.3f} s"
            if traj["break_time"] == traj["break_time"]
            else f"final distance {100 * traj['dist'][-1]:.2f} cm"
        )
        print(f"{args.method} N={params.n_robots} to ({target[0]:g}, {target[1]:g}): {ending}")
        with video.staged() as path:
            frames = render_video(
                params,
                traj,
                path,
                camera=args.camera,
                fps=args.fps,
                width=args.width,
                height=args.height,
                method=args.method,
            )
        buf = io.BytesIO()
        note = json.dumps({"method": args.method, "target": target.tolist(), "params": params_record(params)})
        episode_figure([traj], [args.method], params).savefig(
            buf, format="png", dpi=120, metadata={"Description": note}
        )
        png.write_bytes(buf.getvalue())
    print(f"wrote {show(video.path)} ({frames} frames) and {show(png.path)} in {time.perf_counter() - start:.1f} s")
    return 0
