"""Episode figures in the style of the paper's Figs. 8-9: one column per method, three rows:
(a) the object's path in the plane, (b) distance to the target vs time, (c) voltages vs time.

An episode is a dict with "time" (S,), "obj_pos" (S, 2), "dist" (S,), "volts" (S, N) and
"target" (2,), as :func:`cable_mj.reports.render.simulate` returns; for the batched environment's
``trajectories`` take one row with :func:`episode`. Figures use matplotlib's object API
(no pyplot, no display), so they render headless with the Agg canvas.
"""

from __future__ import annotations

import string
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from cable_mj.physics.params import CableParams

PER_EPISODE = ("obj_pos", "dist", "volts", "tension", "target")


def episode(trajectories: dict, b: int) -> dict:
    """Episode ``b`` of the evaluator's batched trajectories (time is shared by all rows)."""
    return {"time": trajectories["time"], **{k: trajectories[k][b] for k in PER_EPISODE if k in trajectories}}


def plot_path(ax, traj: dict, params: CableParams) -> None:
    """The object's path among the robots, with the workspace, start and target (2 cm ring)."""
    ring = np.vstack([params.workspace, params.workspace[:1]])
    ax.plot(ring[:, 0], ring[:, 1], color="tab:green", lw=0.8, label="workspace")
    ax.scatter(*params.robots.T, s=60, color="tab:blue", zorder=3, label="robots")
    for i, (x, y) in enumerate(params.robots):
        ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    path = traj["obj_pos"]
    ax.plot(path[:, 0], path[:, 1], color="tab:orange", lw=1.0, label="object path")
    ax.plot(*path[0], "ko", ms=4, label="start")
    ax.plot(*traj["target"], "rx", ms=7, label="target")
    ax.add_patch(Circle(traj["target"], params.arrival_radius, fill=False, color="r", lw=0.8))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.margins(0.12)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=3)


def plot_distance(ax, traj: dict, params: CableParams) -> None:
    """Distance to the target vs time, with the arrival radius."""
    ax.plot(traj["time"], 100 * traj["dist"], color="tab:orange")
    ax.axhline(100 * params.arrival_radius, color="r", ls="--", lw=0.8, label=f"{100 * params.arrival_radius:g} cm")
    ax.set_xlim(0, params.episode_s)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to target [cm]")
    ax.legend(fontsize=7)


def plot_voltages(ax, traj: dict, params: CableParams) -> None:
    """Each robot's motor voltage vs time (sample k holds from t_k to t_k+1)."""
    for i, volts in enumerate(np.asarray(traj["volts"]).T):
        ax.step(traj["time"], volts, where="post", lw=0.8, label=f"robot {i}")
    ax.set_xlim(0, params.episode_s)
    ax.set_ylim(-1.05 * params.max_voltage, 1.05 * params.max_voltage)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("voltage [V]")
    ax.legend(fontsize=7, loc="lower right", ncol=min(params.n_robots, 3))


def plot_episode(
    axes: Sequence | np.ndarray, traj: dict, params: CableParams, letters: str = "abc", label: str = ""
) -> None:
    """The three panels of one episode on ``axes`` (top to bottom), titled "(a) label" etc."""
    names = ("path", "distance", "voltages")
    for ax, draw, letter, name in zip(axes, (plot_path, plot_distance, plot_voltages), letters, names):
        draw(ax, traj, params)
        ax.set_title(f"({letter}) {label} {name}".replace("  ", " "), fontsize=9)


def episode_figure(trajectories: Sequence[dict], labels: Sequence[str], params: CableParams) -> Figure:
    """One column per episode (e.g. GFS and Q-learning on the same scenario), panels lettered
    down each column as in the paper: (a)-(c), (d)-(f), ..."""
    fig = Figure(figsize=(4.6 * len(trajectories), 11), layout="constrained")
    axes = fig.subplots(3, len(trajectories), squeeze=False)
    for col, (traj, label) in enumerate(zip(trajectories, labels)):
        plot_episode(axes[:, col], traj, params, string.ascii_lowercase[3 * col : 3 * col + 3], label)
    return fig


def success_share(curve: dict, split: str) -> np.ndarray | None:
    """A learning curve's strict successes on ``split`` ("train", "validation") as shares."""
    if f"{split}_success_share" in curve:
        return np.array(curve[f"{split}_success_share"], dtype=float)
    if f"{split}_successes" in curve:
        return np.array(curve[f"{split}_successes"], dtype=float) / curve["sizes"][split]
    return None


def learning_curve_figure(curves: Sequence[tuple[str, dict]]) -> Figure:
    """One row per controller's learning curve (as saved in its metadata): (left) Eqn 2 cost on
    the training and validation episodes, and the objective the learner minimised where it
    has one; (right) strict successes as a share of the training and validation episodes."""
    fig = Figure(figsize=(10, 2.6 * len(curves)), layout="constrained")
    axes = fig.subplots(len(curves), 2, squeeze=False)
    for (label, curve), (ax_cost, ax_ok) in zip(curves, axes):
        x = np.array(curve[curve["x"]], dtype=float)
        for name, style in (
            ("train_eqn2", "-"),
            ("validation_eqn2", "-"),
            ("train_objective", "--"),
            ("validation_objective", "--"),
        ):
            if name in curve:
                ax_cost.plot(
                    x,
                    np.array(curve[name], dtype=float),
                    style,
                    lw=1.0,
                    label=name.replace("_eqn2", " Eqn 2").replace("_", " "),
                )
        ax_cost.set_yscale("log")
        ax_cost.set_ylabel("mean cost")
        ax_cost.set_title(f"{label}: cost", fontsize=9)
        ax_cost.legend(fontsize=7)
        for split in ("train", "validation"):
            share = success_share(curve, split)
            if share is not None:
                ax_ok.plot(
                    x,
                    100 * share,
                    lw=1.0,
                    label=f"{split} ({curve['sizes'][split]} episodes)"
                    if curve["sizes"][split] > 1
                    else f"{split} (the block's episodes, exploring)",
                )
        ax_ok.set_ylim(-3, 103)
        ax_ok.set_ylabel("strict successes [%]")
        ax_ok.set_title(f"{label}: successes", fontsize=9)
        ax_ok.legend(fontsize=7, loc="lower right")
        for ax in (ax_cost, ax_ok):
            ax.set_xlabel(curve["x"])
    return fig
