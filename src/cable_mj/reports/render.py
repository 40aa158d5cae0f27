"""Headless videos of one episode: simulate in the suite, then replay the states into a renderer.

Rendering runs on software EGL (no GPU, no display): importing :mod:`cable_mj` sets
``MUJOCO_GL=egl`` unless the user chose a backend.

Simulation and drawing are separate: :func:`simulate` records the episode at every control
step through the batched environment's recorder (the trajectory :mod:`cable_mj.reports.plots` draws),
and :func:`render_video` replays into MuJoCo, for each video frame, the recorded state nearest
that frame's time. Cables are coloured by tension:
slack grey, home tension blue, near break red. The object's path is drawn as a faint trail,
the workspace polygon as a thin outline, each robot carries its index, and a label gives time
and distance to the target. A title (method, N, target) and a legend of the tension colours are
drawn once with matplotlib and laid over every frame.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import imageio_ffmpeg
import mediapy
import mujoco
import numpy as np

from cable_mj.envs.policy import DecentralisedPolicy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import check_targets
from cable_mj.errors import CableMJError
from cable_mj.physics.model import render_model
from cable_mj.physics.params import CableParams
from cable_mj.reports.plots import episode

CAMERAS = ("top", "perspective")
#: cable colour when slack, at the home tension and at the breaking tension.
SLACK, HOME, BREAK = (0.6, 0.6, 0.6, 1.0), (0.15, 0.35, 0.9, 1.0), (0.9, 0.1, 0.1, 1.0)
TRAIL_RGBA = (0.95, 0.5, 0.05, 0.6)
WORKSPACE_RGBA = (0.2, 0.6, 0.3, 0.8)
#: at most this many segments in the object's trail (points are thinned; each costs render time).
TRAIL_SEGMENTS = 120
#: robot index labels sit this far outside each robot, m.
ROBOT_LABEL_OFFSET = 0.07


def simulate(
    params: CableParams, policy: DecentralisedPolicy, target, backend: str = "mujoco", path=None, faults=None
) -> dict:
    """Run one ``params.episode_s`` episode on the batched environment, recorded at every control step.

    Returns a dict of arrays over S samples (t_k = k * control period, up to the end or the
    control step in which a cable broke): "time" (S,), "obj_pos" (S, 2), "dist" (S,), "volts"
    (S, N) (in effect from t_k), "tension" (S, N), "qpos" (S, 2 + N) (MuJoCo's qpos, for replay),
    "target_path" (S, 2) (the target at t_k); plus "target" (2,) (the first) and "break_time"
    (s, or nan). A moving target: ``path`` (K + 1, 2) and ``target`` None. ``faults``: the
    episode's mid-episode perturbations (a one-row :class:`~cable_mj.envs.perturbations.Faults`)."""
    goal = (
        {"targets": check_targets(params, target)[:1]}
        if path is None
        else {"targets": None, "paths": np.asarray(path)[None]}
    )
    done = run_episodes(params, policy, backend=backend, record=True, faults=faults, **goal)
    assert done.trajectories is not None  # recorded: record=True
    periods = int(np.ceil(done.t_end[0] / params.control_period - 1e-9))  # run, the one a cable broke in included
    last = periods + 1  # samples t_0 .. t_periods
    traj = {key: value[:last] for key, value in episode(done.trajectories, 0).items() if key != "target"}
    return {
        **traj,
        "qpos": done.trajectories["qpos"][0, :last],
        "target": done.trajectories["target"][0],
        "target_path": done.trajectories["target_path"][0, :last],
        "break_time": float(done.t_end[0]) if done.broken[0] else np.nan,
    }


def cable_colours(tension: np.ndarray, params: CableParams) -> np.ndarray:
    """RGBA per cable, (N, 4): grey when slack, blue at home tension, red at the breaking tension."""
    knots = [0.0, params.initial_cable_length - params.rest_length, params.break_length - params.rest_length]
    stretch = np.asarray(tension) / params.stiffness
    stops = np.array([SLACK, HOME, BREAK])
    return np.stack([np.interp(stretch, knots, stops[:, c]) for c in range(4)], axis=-1)


def frame_samples(time: np.ndarray, fps: float) -> np.ndarray:
    """Index of the recorded sample nearest each frame time k / fps, up to the episode's end."""
    frames = np.arange(int(np.floor(time[-1] * fps + 1e-9)) + 1) / fps
    return np.clip(np.searchsorted(time, frames - 0.5 * (time[1] - time[0])), 0, len(time) - 1)


def _add_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    """Claim the next free user geom in ``scene`` (None when it is full)."""
    if scene.ngeom >= scene.maxgeom:
        return None
    scene.ngeom += 1
    return scene.geoms[scene.ngeom - 1]


def _add_polyline(scene: mujoco.MjvScene, points: np.ndarray, z: float, rgba, width: float) -> None:
    """Line segments through ``points`` (K, 2) at height ``z``."""
    ends = np.column_stack([points, np.full(len(points), z)])  # built once: this runs twice a frame
    zero, frame, colour = np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32)
    for a, b in zip(ends[:-1], ends[1:]):
        geom = _add_geom(scene)
        if geom is None:
            return
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, zero, zero, frame, colour)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width, a, b)


def _add_label(scene: mujoco.MjvScene, text: str, pos) -> None:
    geom = _add_geom(scene)
    if geom is not None:
        mujoco.mjv_initGeom(
            geom,
            mujoco.mjtGeom.mjGEOM_LABEL,
            np.zeros(3),
            np.asarray(pos, dtype=float),
            np.eye(3).ravel(),
            np.ones(4, dtype=np.float32),
        )
        geom.label = text


def _decorate(scene, params: CableParams, traj: dict, s: int) -> None:
    """Trail of the path so far, workspace outline, robot indices and the time/distance label."""
    stride = max(1, s // TRAIL_SEGMENTS)
    trail = traj["obj_pos"][np.r_[0:s:stride, s]]
    _add_polyline(scene, np.vstack([params.workspace, params.workspace[:1]]), -0.0195, WORKSPACE_RGBA, 1.5)
    _add_polyline(scene, trail, 0.0, TRAIL_RGBA, 2.5)
    outward = params.robots - params.home_object_position
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    for i, xy in enumerate(params.robots + ROBOT_LABEL_OFFSET * outward):
        _add_label(scene, str(i), [xy[0], xy[1], 0.02])
    corner = -0.9 * 1.25 * np.abs(params.robots).max()  # near the table's front-left corner (model.py sizes it)
    _add_label(scene, f"t={traj['time'][s]:5.2f} s   d={100 * traj['dist'][s]:5.1f} cm", [corner, corner, 0])


def video_title(params: CableParams, traj: dict, method: str | None = None) -> str:
    """ "gfs, N=5, target (+0.20, -0.10) m": what the video shows, in one line."""
    x, y = traj["target"]
    return ", ".join([*([method] if method else []), f"N={params.n_robots}", f"target ({x:+.2f}, {y:+.2f}) m"])


def overlay(params: CableParams, title: str, width: int, height: int) -> np.ndarray:
    """The title (top left) and the tension-colour legend (right edge) as an RGBA image in [0, 1],
    (height, width, 4), transparent elsewhere: drawn once, laid over every frame."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    fig.patch.set_alpha(0.0)
    size = max(6.0, min(width, 1.5 * height) / 60)  # points: ~8 at 480 x 360
    fig.text(
        0.01,
        0.985,
        title,
        ha="left",
        va="top",
        fontsize=size,
        bbox=dict(facecolor="white", alpha=0.75, edgecolor="none", pad=2),
    )
    breaking = params.stiffness * (params.break_length - params.rest_length)
    home = params.stiffness * (params.initial_cable_length - params.rest_length)
    ax = fig.add_axes((0.89, 0.3, 0.022, 0.4))
    tension = np.linspace(0.0, breaking, 64)
    ax.imshow(cable_colours(tension, params)[::-1, None, :], aspect="auto", extent=(0, 1, 0, breaking))
    ax.set_xticks([])
    ax.set_yticks(
        [0.0, home, breaking], ["slack", f"home\n{home:.0f} N", f"break\n{breaking:.0f} N"], fontsize=0.85 * size
    )
    ax.yaxis.tick_right()
    ax.set_title("cable", fontsize=0.85 * size)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba(), dtype=float) / 255.0


class _Overlay:
    """An RGBA ``layer`` (H, W, 4) in [0, 1], blended over frames on its visible pixels only (the
    title's box and the legend, a few percent of a frame); a transparent pixel leaves the frame as it is."""

    def __init__(self, layer: np.ndarray):
        self.shape = layer.shape[:2]
        self.where = np.nonzero(layer[..., 3] > 0)
        visible = layer[self.where]
        self.keep, self.add = 1.0 - visible[:, 3:], 255.0 * visible[:, :3] * visible[:, 3:]

    def over(self, image: np.ndarray) -> np.ndarray:
        """``image`` (H, W, 3) uint8 with the layer over it, in place."""
        image[self.where] = (image[self.where] * self.keep + self.add).round().astype(np.uint8)
        return image


def frames(
    params: CableParams,
    traj: dict,
    camera: str = "top",
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    method: str | None = None,
    title: str | None = None,
) -> Iterator[np.ndarray]:
    """The video frames of ``traj`` (H, W, 3) uint8 at ``fps``, one recorded state replayed into
    MuJoCo per frame: what :func:`render_video` encodes and a notebook shows inline
    (``mediapy.show_video(list(frames(...)), fps=...)``). ``title`` defaults to
    :func:`video_title` (``method``, N and the target)."""
    if camera not in CAMERAS:  # checked now, before a caller opens its output
        raise CableMJError(f"unknown camera {camera!r}; expected one of {list(CAMERAS)}")
    model = render_model(params, width, height)
    layer = _Overlay(overlay(params, title or video_title(params, traj, method), width, height))
    return _replay(params, traj, model, camera, fps, layer)


def _replay(
    params: CableParams, traj: dict, model: mujoco.MjModel, camera: str, fps: int, layer: _Overlay
) -> Iterator[np.ndarray]:
    data = mujoco.MjData(model)
    data.mocap_pos[0, :2] = traj["target"]
    height, width = layer.shape
    with mujoco.Renderer(model, height, width) as renderer:
        for s in frame_samples(traj["time"], fps):
            data.qpos[:] = traj["qpos"][s]
            if "target_path" in traj:  # a moving target
                data.mocap_pos[0, :2] = traj["target_path"][s]
            mujoco.mj_forward(model, data)
            model.tendon_rgba[:] = cable_colours(traj["tension"][s], params)
            renderer.update_scene(data, camera=camera)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # 4x faster on software GL
            _decorate(renderer.scene, params, traj, s)
            yield layer.over(renderer.render())


def render_video(
    params: CableParams,
    traj: dict,
    out: str | Path,
    camera: str = "top",
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    still: str | Path | None = None,
    still_time: float | None = None,
    method: str | None = None,
    title: str | None = None,
) -> int:
    """Write ``traj`` as an H.264 mp4 at ``fps`` (ffmpeg from imageio-ffmpeg); returns the frame count.

    The video appears only when complete (written beside ``out``, then renamed). With ``still``,
    the frame nearest ``still_time`` (default: the last) is also saved as a PNG for reports."""
    images = frames(params, traj, camera, fps, width, height, method, title)
    count = len(frame_samples(traj["time"], fps))
    still_index = count - 1 if still_time is None else min(int(round(still_time * fps)), count - 1)
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.stem}.partial{out.suffix}")
    with mediapy.VideoWriter(partial, (height, width), fps=fps) as writer:
        for k, image in enumerate(images):
            writer.add_image(image)
            if still is not None and k == still_index:
                mediapy.write_image(still, image)
    partial.replace(out)
    return count
