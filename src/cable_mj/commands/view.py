"""``cable-mj view``: MuJoCo's interactive viewer on a team, opened at the ``home`` keyframe.

``python -m mujoco.viewer --mjcf models/cable5.xml`` opens at qpos0 with every motor at 0 V, so the
stretched cables start pulling the spools out at once; this opens where an episode starts: cables
at 1.5 m, motors at the hold voltage that keeps them there.
"""

from __future__ import annotations

import os
import sys

import mujoco

from cable_mj.errors import CableMJError
from cable_mj.physics.model import build_model
from cable_mj.physics.params import CableParams


def register(sub) -> None:
    p = sub.add_parser("view", help="open MuJoCo's interactive viewer on a team at its home keyframe (needs a display)")
    p.add_argument("--robots", type=int, default=5, help="team size N >= 3 (default 5)")
    p.set_defaults(func=run)


def at_home(params: CableParams) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The model and its data at the ``home`` keyframe (ctrl = the hold voltage)."""
    model = build_model(params)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return model, data


def has_display() -> bool:
    """An X or Wayland display on Linux; macOS and Windows always have one."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_window_system() -> None:
    """GLFW, which the viewer opens its window with, can reach the display (an unreachable one
    would end the viewer with GLFW's message and exit status 1)."""
    import warnings

    import glfw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ready = glfw.init()
    if not ready:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or "the display"
        raise CableMJError(
            f"cannot open a window on {where} (GLFW could not connect); "
            "headless, use `cable-mj render` for a video instead"
        )
    glfw.terminate()


def run(args) -> int:
    params = CableParams(n_robots=args.robots)
    if not has_display():
        raise CableMJError(
            "no display to open a window on (DISPLAY is not set); use `cable-mj render` for a video instead"
        )
    check_window_system()
    model, data = at_home(params)
    import mujoco.viewer

    try:
        mujoco.viewer.launch(model, data)
    except mujoco.FatalError as err:
        raise CableMJError(f"the viewer could not open a window: {err}") from None
    return 0
