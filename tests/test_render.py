"""Headless rendering: a short episode gives a readable mp4 and a PNG; cables show tension."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio_ffmpeg  # noqa: E402
import matplotlib.image  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from cable_mj import cli  # noqa: E402
from cable_mj.envs.policy import baseline_policy  # noqa: E402
from cable_mj.physics.params import CableParams  # noqa: E402
from cable_mj.reports.plots import episode_figure  # noqa: E402
from cable_mj.reports.render import BREAK, HOME, SLACK, cable_colours, frame_samples, render_video, simulate  # noqa: E402

PARAMS = CableParams(n_robots=3, episode_s=1.0)
SIZE = (120, 160)  # height, width


def read_video(path) -> np.ndarray:
    """Frames (T, H, W, 3) via imageio-ffmpeg's binary (mediapy's reader passes an option ffmpeg 8 dropped)."""
    frames = imageio_ffmpeg.read_frames(str(path))
    width, height = next(frames)["size"]
    return np.stack([np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in frames])


@pytest.fixture(scope="module")
def trajectory():
    return simulate(PARAMS, baseline_policy(PARAMS), [0.1, -0.05])


def test_trajectory_samples_every_control_step(trajectory):
    assert trajectory["time"].shape == (51,)
    np.testing.assert_allclose(np.diff(trajectory["time"]), 0.02)
    assert trajectory["volts"].shape == trajectory["tension"].shape == (51, 3)
    assert trajectory["dist"][-1] < trajectory["dist"][0]
    assert np.isnan(trajectory["break_time"])


def test_frames_follow_the_fps_clock(trajectory):
    idx = frame_samples(trajectory["time"], 30)
    assert len(idx) == 31 and idx[0] == 0 and idx[-1] == 50
    assert np.abs(trajectory["time"][idx] - np.arange(31) / 30).max() <= 0.01 + 1e-12


def test_cli_writes_a_valid_mp4_and_png(tmp_path, capsys):
    out = tmp_path / "renders" / "short.mp4"
    code = cli.main(
        [
            "render",
            "--robots",
            "3",
            "--target",
            "0.1",
            "-0.05",
            "--out",
            str(out),
            "--seconds",
            "1",
            "--width",
            str(SIZE[1]),
            "--height",
            str(SIZE[0]),
            "--camera",
            "perspective",
        ]
    )
    assert code == 0 and "31 frames" in capsys.readouterr().out
    video = read_video(out)
    assert video.shape == (31, *SIZE, 3)
    assert video.std() > 10  # a picture, not a blank frame
    png = matplotlib.image.imread(out.with_suffix(".png"))
    assert png.ndim == 3 and min(png.shape[:2]) > 500


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--robots", "2", "--target", "0", "0"], "n_robots must be an integer >= 3"),
        (["--target", "0.45", "0.3"], "outside the 3-robot workspace"),
        (["--target", "0", "0", "--width", "161"], "even number of pixels"),
        (["--target", "0", "0", "--method", "dqn"], "unknown method 'dqn'"),
    ],
)
def test_cli_bad_input_is_one_line(tmp_path, capsys, argv, message):
    assert cli.main(["render", "--out", str(tmp_path / "x.mp4"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_cable_colour_follows_tension():
    breaking = PARAMS.stiffness * (PARAMS.break_length - PARAMS.rest_length)
    home = PARAMS.stiffness * (PARAMS.initial_cable_length - PARAMS.rest_length)
    np.testing.assert_allclose(cable_colours([0.0, home, breaking, 2 * breaking], PARAMS), [SLACK, HOME, BREAK, BREAK])
    reds = cable_colours(np.linspace(0, breaking, 5), PARAMS)[:, 0]
    assert np.all(np.diff(reds[2:]) > 0)


def _red_pixels(frame: np.ndarray) -> int:
    """Red pixels left of the tension legend (whose top end is red in every frame)."""
    frame = frame[:, : int(0.85 * frame.shape[1])]
    r, g, b = (frame[..., c].astype(int) for c in range(3))
    return int(np.sum((r - g > 50) & (r - b > 50)))


def test_taut_cables_render_red(trajectory, tmp_path):
    breaking = PARAMS.stiffness * (PARAMS.break_length - PARAMS.rest_length)
    counts = []
    for tension in (0.0, 0.99 * breaking):
        traj = dict(trajectory, tension=np.full_like(trajectory["tension"], tension))
        render_video(PARAMS, traj, tmp_path / "c.mp4", fps=5, width=SIZE[1], height=SIZE[0])
        counts.append(_red_pixels(read_video(tmp_path / "c.mp4")[0]))
    assert counts[1] > 20 and counts[0] < counts[1] / 5  # the target's red dot is a few pixels


def test_episode_figure_puts_one_column_per_method(trajectory):
    fig = episode_figure([trajectory, trajectory], ["GFS", "Q"], PARAMS)
    titles = [ax.get_title() for ax in fig.axes]
    assert len(fig.axes) == 6 and titles[0].startswith("(a) GFS") and "(f) Q voltages" in titles


def test_still_frame_is_the_video_frame(trajectory, tmp_path):
    out, still = tmp_path / "v.mp4", tmp_path / "still.png"
    render_video(PARAMS, trajectory, out, fps=10, width=SIZE[1], height=SIZE[0], still=still, still_time=0.5)
    assert out.exists() and not list(tmp_path.glob(".*partial*"))
    image = matplotlib.image.imread(still)
    assert image.shape[:2] == SIZE
    assert np.abs(image[..., :3] * 255 - read_video(out)[5]).mean() < 8  # equal up to H.264 loss
