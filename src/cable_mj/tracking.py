"""Following a moving target: the ``track`` task's standard episodes, scored and filmed.

Every method meets the same paths: the task's standard draws for a split and team size
(:func:`cable_mj.tasks.standard_rng`), one path per episode. Tracking is scored from the task's
settle time on (:class:`cable_mj.batch.BatchEnv`): the RMS and the largest distance between
object and target, and the fraction of physics steps the object is within the 2 cm arrival
radius of the target where it is now.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cable_mj.batch import Episodes
from cable_mj.params import CableParams
from cable_mj.policy import DecentralisedPolicy
from cable_mj.rollout import run_episodes
from cable_mj.tasks import EpisodeDraw, get_task, standard_rng


def standard_paths(params: CableParams, count: int = 100, split: str = "test", task: str = "track") -> EpisodeDraw:
    """The task's standard draws (paths, speeds, shapes) for ``params``' team and ``split``."""
    spec = get_task(task)
    return spec.draw(params, count, standard_rng(spec, params.n_robots, split))


def summarize_tracking(episodes: Episodes, draw: EpisodeDraw, task: str = "track") -> dict:
    """Mean RMS and max error (m), mean fraction of time within the radius, broken episodes;
    the same per path shape (``by_shape``)."""
    def block(rows: np.ndarray) -> dict:
        return {"n": int(rows.sum()), "broken": int(episodes.broken[rows].sum()),
                "mean_rms_error_m": float(np.nanmean(episodes.rms_error[rows])),
                "mean_max_error_m": float(np.nanmean(episodes.max_error[rows])),
                "mean_inside_fraction": float(np.nanmean(episodes.inside_fraction[rows]))}

    shape = draw.values["shape"]
    shapes = get_task(task).paths
    return {**block(np.ones(len(shape), bool)),
            "by_shape": {shapes[k]: block(shape == k) for k in range(len(shapes)) if (shape == k).any()}}


def evaluate(params: CableParams, policy: DecentralisedPolicy, count: int = 100, split: str = "test",
             backend: str = "twin", task: str = "track") -> dict:
    """``policy`` on the standard paths: :func:`summarize_tracking` of the episodes."""
    draw = standard_paths(params, count, split, task)
    episodes = run_episodes(params, policy, None, backend=backend, **draw.episode_kwargs())
    return summarize_tracking(episodes, draw, task)


def video(params: CableParams, policy: DecentralisedPolicy, out: str | Path, index: int = 0, split: str = "test",
          task: str = "track", **render_options) -> dict:
    """Film standard episode ``index`` in MuJoCo (the target marker follows its path); returns
    the recorded trajectory."""
    from cable_mj.render import render_video, simulate

    draw = standard_paths(params, index + 1, split, task)
    traj = simulate(params, policy, None, backend="mujoco", path=draw.paths[index])
    render_video(params, traj, out, **render_options)
    return traj

