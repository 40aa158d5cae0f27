"""Videos say what they show: a title (method, N, target), each robot's index and a legend of the
tension colours."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from cable_mj.physics.model import render_model  # noqa: E402
from cable_mj.physics.params import CableParams  # noqa: E402
from cable_mj.reports.render import BREAK, SLACK, _decorate, overlay, render_video, video_title  # noqa: E402
from tests.test_render import read_video  # noqa: E402

PARAMS = CableParams(n_robots=5, episode_s=0.4, hold_s=0.2)


def resting_trajectory(params: CableParams, target=(0.2, -0.1)) -> dict:
    """The team held at home for the episode, recorded every control step."""
    steps = params.n_control_steps + 1
    home = np.concatenate([params.home_object_position, params.home_reel_lengths])
    tension = params.stiffness * (params.initial_cable_length - params.rest_length)
    obj = np.tile(params.home_object_position, (steps, 1))
    return {
        "time": np.arange(steps) * params.control_period,
        "obj_pos": obj,
        "dist": np.linalg.norm(obj - np.asarray(target), axis=1),
        "volts": np.full((steps, params.n_robots), params.hold_voltage),
        "tension": np.full((steps, params.n_robots), tension),
        "qpos": np.tile(home, (steps, 1)),
        "target": np.asarray(target, dtype=float),
        "break_time": np.nan,
    }


def test_title_names_method_team_and_target():
    traj = resting_trajectory(PARAMS)
    assert video_title(PARAMS, traj, "gfs") == "gfs, N=5, target (+0.20, -0.10) m"
    assert video_title(PARAMS, traj) == "N=5, target (+0.20, -0.10) m"


def test_overlay_holds_a_title_and_a_tension_legend():
    layer = overlay(PARAMS, "gfs, N=5, target (+0.20, -0.10) m", 480, 360)
    assert layer.shape == (360, 480, 4)
    alpha = layer[..., 3]
    assert alpha[:20, :150].mean() > 0.5  # the title's box, top left
    assert alpha[60:300, 120:360].max() == 0  # the table stays clear
    # the colour bar (x 427-438, y 108-252): red at the top, grey at the bottom
    np.testing.assert_allclose(layer[110:113, 431:434, :3].mean(axis=(0, 1)), BREAK[:3], atol=0.06)
    np.testing.assert_allclose(layer[247:250, 431:434, :3].mean(axis=(0, 1)), SLACK[:3], atol=0.06)


def test_every_robot_is_labelled_with_its_index():
    model = render_model(PARAMS, 480, 360)
    data = mujoco.MjData(model)
    scene = mujoco.MjvScene(model, maxgeom=1000)
    _decorate(scene, PARAMS, resting_trajectory(PARAMS), 3)
    labels = [scene.geoms[k].label for k in range(scene.ngeom) if scene.geoms[k].type == mujoco.mjtGeom.mjGEOM_LABEL]
    assert [str(i) for i in range(PARAMS.n_robots)] == labels[: PARAMS.n_robots]
    del data


def test_video_frames_carry_the_overlay(tmp_path):
    out = tmp_path / "v.mp4"
    render_video(PARAMS, resting_trajectory(PARAMS), out, fps=10, width=480, height=360, method="gfs")
    frames = read_video(out)
    assert frames.shape == (5, 360, 480, 3)
    # the legend's red end sits where the overlay put it, in every frame
    red = frames[:, 112:116, 431:434].reshape(len(frames), -1, 3).mean(axis=1)
    assert np.all(red[:, 0] > 150) and np.all(red[:, 2] < 120)
