"""Following a moving target: the ``track`` task's standard episodes, scored and filmed.

Every method meets the same paths: the task's standard draws for a split and team size
(:func:`cable_mj.envs.tasks.standard_rng`), one path per episode. Tracking is scored from the task's
settle time on (:class:`cable_mj.envs.batch.BatchEnv`): the RMS and the largest distance between
object and target, and the fraction of physics steps the object is within the 2 cm arrival
radius of the target where it is now.

``cable-mj tracking --out renders/track`` compares the methods (markdown, JSON, a
MuJoCo video of each with the target marker moving).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cable_mj import methods
from cable_mj.envs.batch import Episodes
from cable_mj.envs.moving_targets import speed_limit
from cable_mj.envs.policy import DecentralisedPolicy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import EpisodeDraw, get_task, standard_rng
from cable_mj.methods import load_policy
from cable_mj.physics.params import CableParams
from cable_mj.reports.parts import publish


def standard_paths(params: CableParams, count: int = 100, split: str = "test", task: str = "track") -> EpisodeDraw:
    """The task's standard draws (paths, speeds, shapes) for ``params``' team and ``split``."""
    spec = get_task(task)
    return spec.draw(params, count, standard_rng(spec, params.n_robots, split))


def summarize_tracking(episodes: Episodes, draw: EpisodeDraw, task: str = "track") -> dict:
    """Mean RMS and max error (m), mean fraction of time within the radius, broken episodes;
    the same per path shape (``by_shape``)."""

    def block(rows: np.ndarray) -> dict:
        return {
            "n": int(rows.sum()),
            "broken": int(episodes.broken[rows].sum()),
            "mean_rms_error_m": float(np.nanmean(episodes.rms_error[rows])),
            "mean_max_error_m": float(np.nanmean(episodes.max_error[rows])),
            "mean_inside_fraction": float(np.nanmean(episodes.inside_fraction[rows])),
        }

    shape = draw.values["shape"]
    shapes = get_task(task).paths
    return {
        **block(np.ones(len(shape), bool)),
        "by_shape": {shapes[k]: block(shape == k) for k in range(len(shapes)) if (shape == k).any()},
    }


def evaluate(
    params: CableParams,
    policy: DecentralisedPolicy,
    count: int = 100,
    split: str = "test",
    backend: str = "twin",
    task: str = "track",
) -> dict:
    """``policy`` on the standard paths: :func:`summarize_tracking` of the episodes."""
    draw = standard_paths(params, count, split, task)
    episodes = run_episodes(params, policy, None, backend=backend, **draw.episode_kwargs())
    return summarize_tracking(episodes, draw, task)


def video(
    params: CableParams,
    policy: DecentralisedPolicy,
    out: str | Path,
    index: int = 0,
    split: str = "test",
    task: str = "track",
    **render_options,
) -> dict:
    """Film standard episode ``index`` in MuJoCo (the target marker follows its path, the title
    names the path); returns the recorded trajectory."""
    from cable_mj.reports.render import render_video, simulate

    draw = standard_paths(params, index + 1, split, task)
    assert draw.paths is not None  # a moving-target task
    traj = simulate(params, policy, None, backend="mujoco", path=draw.paths[index])
    shape = get_task(task).paths[int(draw.values["shape"][index])]
    title = f"{policy.name}, N={params.n_robots}, moving target: {shape} at {draw.values['speed_ms'][index]:.3f} m/s"
    render_video(params, traj, out, title=title, **render_options)
    return traj


# -- the comparison ------------------------------------------------------------------------------
#: What the comparison runs by default: the registry's methods marked ``tracking``.
METHODS = methods.names(tracking=True)


def table(rows: list[dict]) -> str:
    """Markdown: one row per method and team, the error in cm, per shape the RMS error."""
    shapes = get_task("track").paths
    head = ["method", "N", "RMS error (cm)", "max error (cm)", "time within 2 cm", "broken"] + [
        f"RMS {s} (cm)" for s in shapes
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        per = [f"{100 * r['by_shape'][s]['mean_rms_error_m']:.2f}" if s in r["by_shape"] else "—" for s in shapes]
        lines.append(
            f"| {r['method']} | {r['n_robots']} | {100 * r['mean_rms_error_m']:.2f} | "
            f"{100 * r['mean_max_error_m']:.2f} | {100 * r['mean_inside_fraction']:.0f} % | "
            f"{r['broken']}/{r['n']} | " + " | ".join(per) + " |"
        )
    return "\n".join(lines)


def report(methods, robots, n_test: int, backend: str, videos: int, video_path: int, out: Path, command: str) -> None:
    """Every method on ``n_test`` standard test paths per team, the table and (``videos``: that
    team size, 0 for none) one video per method of test path ``video_path``, published in ``out``."""
    rows = []
    for n in robots:
        params = CableParams(n_robots=n)
        for method in methods:
            result = evaluate(params, load_policy(method, params), n_test, backend=backend)
            rows.append({"method": method, "n_robots": n, "backend": backend, **result})
    draw = standard_paths(CableParams(n_robots=videos or 3), video_path + 1)
    lines = [
        f"Regenerate with `{command}`. Task `track`: {get_task('track').summary}; {n_test} standard test "
        f"paths per team, backend `{backend}`; the motors' speed limit is "
        f"{speed_limit(CableParams()):.3f} m/s (cable_mj.envs.moving_targets).",
        "",
        table(rows),
        "",
    ]
    if videos:
        params = CableParams(n_robots=videos)
        shape = get_task("track").paths[int(draw.values["shape"][video_path])]
        lines += [
            f"Videos (MuJoCo, {videos} robots, test path {video_path}: a {shape} at "
            f"{draw.values['speed_ms'][video_path]:.3f} m/s):",
            "",
        ]
        for method in methods:
            name = f"track_{method}{videos}.mp4"
            video(params, load_policy(method, params), out / name, index=video_path, fps=25, width=480, height=360)
            lines.append(f"- [{method}]({name})")
    publish(out, "track", command, "\n".join(lines) + "\n", rows)
