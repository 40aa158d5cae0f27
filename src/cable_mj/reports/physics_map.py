"""Where each method fails inside ``reach-random``'s ranges: strict successes and arrival on a grid
of object mass x motor speed.

The ladder scores each method at a few operating points and on episodes drawn from the whole
range; this map shows *where* in the range a controller breaks. Each cell runs the method on the
first ``count`` of reach-random's test targets with the cell's mass and motor no-load speed
(log-spaced over the task's ranges) and everything else nominal: the task's stiffness, no sensor
noise, no delay, so the map shows the physics alone. A learned row runs the controller the
ladder runs on reach-random. The known-physics bound is not mapped: it is the oracle, cell by
cell (tests/test_bound.py); the adaptive bound, which measures its motor, is.

    cable-mj physics-map --out DIR      # alone; the study runs it as its part "physics-map"
"""

from __future__ import annotations

import numpy as np

from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import get_task, standard_targets
from cable_mj.io.controller_files import shipped_path
from cable_mj.methods import load_policy
from cable_mj.physics import libm
from cable_mj.reports import ladder

TASK = "reach-random"
#: The two axes, fields of the task's ranges: rows of the map, then columns.
AXES = ("mass", "noload_speed")
#: A cell counts as held when at least this share of its episodes succeed.
HELD = 0.95


def default_rows() -> tuple[str, ...]:
    """The ladder's rows but the known-physics bound (the oracle here, cell by cell)."""
    return tuple(r for r in ladder.METHODS if r != "bound")


def axes(points: int) -> dict[str, np.ndarray]:
    """Each axis's values: ``points`` log-spaced over the task's range (both axes are log-uniform there)."""
    ranges = {name: (low, high) for name, low, high in get_task(TASK).ranges}
    return {name: libm.geomspace(*ranges[name], points) for name in AXES}  # libm: any CPU's bits


def measure(row: str, n_robots: int, points: int, count: int) -> dict:
    """One method's map at N robots: successes (points x points, of ``count``) and mean arrival (s, None where none arrived)."""
    method, _ = ladder.parse_row(row)
    task = get_task(TASK)
    params = task.params(n_robots=n_robots)
    targets = standard_targets(task, params, "test", count)
    values = axes(points)
    cells = [(m, v) for m in values[AXES[0]] for v in values[AXES[1]]]
    systems = [params.replace(**{AXES[0]: float(m), AXES[1]: float(v)}) for m, v in cells]
    physics = [system for system in systems for _ in targets]
    name, trained_on = ladder.cell_controller(row, TASK, n_robots)
    policy = load_policy(method, params, None if name is None else shipped_path(name), task=TASK)
    episodes = run_episodes(params, policy, np.tile(targets, (len(cells), 1)), backend="twin", physics=physics)
    success = episodes.success.reshape(points, points, count)
    arrival = episodes.arrival_time.reshape(points, points, count)
    arrived = np.isfinite(arrival).sum(-1)
    total = np.where(np.isfinite(arrival), arrival, 0.0).sum(-1)
    mean_arrival = np.where(arrived > 0, total / np.maximum(arrived, 1), np.nan)
    return {
        "method": row,
        "n_robots": n_robots,
        "controller": name,
        "trained_on": trained_on,
        "n": count,
        AXES[0]: values[AXES[0]].tolist(),
        AXES[1]: values[AXES[1]].tolist(),
        "successes": success.sum(-1).tolist(),
        "mean_arrival_s": [[None if np.isnan(t) else float(t) for t in line] for line in mean_arrival],
    }


def physics_map(rows=None, teams=(5,), points: int = 6, count: int = 20, bar=None) -> list[dict]:
    """Every row's map at each team size (the oracle's among them when it is a row)."""
    out = []
    for n in teams:
        for row in rows or default_rows():
            out.append(measure(row, n, points, count))
            if bar is not None:
                bar.update()
    return out


def summary(maps: list[dict]) -> list[dict]:
    """Per map: the cells held (>= :data:`HELD` of their episodes) and lost (no success), and the
    mean arrival over the cells where both arrived as a ratio to the oracle's on the same cells."""
    oracle = {m["n_robots"]: np.array(m["mean_arrival_s"], dtype=float) for m in maps if m["method"] == "oracle"}
    out = []
    for m in maps:
        success = np.array(m["successes"])
        arrival = np.array(m["mean_arrival_s"], dtype=float)
        ref = oracle.get(m["n_robots"], np.full(arrival.shape, np.nan))
        both = np.isfinite(arrival) & np.isfinite(ref)
        out.append(
            {
                "method": m["method"],
                "n_robots": m["n_robots"],
                "held": int((success >= HELD * m["n"]).sum()),
                "cells": int(success.size),
                "lost": int((success == 0).sum()),
                "arrival_vs_oracle": round(float(arrival[both].mean() / ref[both].mean()), 3) if both.any() else None,
            }
        )
    return out


def figure(maps: list[dict], n_robots: int, label=lambda m: m):
    """One panel per method: successes per cell (colour and number) and, below the number, the
    mean arrival as a multiple of the oracle's in that cell."""
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    mine = [m for m in maps if m["n_robots"] == n_robots]
    oracle = next((np.array(m["mean_arrival_s"], dtype=float) for m in mine if m["method"] == "oracle"), None)
    cols = min(3, len(mine))
    rows = -(-len(mine) // cols)
    fig = Figure(figsize=(4.2 * cols, 3.9 * rows), layout="constrained")
    axs = np.atleast_1d(fig.subplots(rows, cols)).reshape(-1)
    for ax, m in zip(axs, mine):
        success = np.array(m["successes"])
        arrival = np.array(m["mean_arrival_s"], dtype=float)
        image = ax.imshow(success, origin="lower", cmap="RdYlGn", norm=Normalize(0, m["n"]), aspect="auto")
        for (i, j), s in np.ndenumerate(success):
            ratio = arrival[i, j] / oracle[i, j] if oracle is not None and np.isfinite(arrival[i, j]) else np.nan
            text = f"{s}" + ("" if np.isnan(ratio) else f"\nx{ratio:.1f}")
            ax.text(j, i, text, ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(m[AXES[1]])), [f"{v:.2g}" for v in m[AXES[1]]], fontsize=7)
        ax.set_yticks(range(len(m[AXES[0]])), [f"{v:.2g}" for v in m[AXES[0]]], fontsize=7)
        ax.set_xlabel("motor no-load speed (m/s)")
        ax.set_ylabel("object mass (kg)")
        ax.set_title(label(m["method"]), fontsize=9)
    for ax in axs[len(mine) :]:
        ax.set_visible(False)
    fig.colorbar(image, ax=axs.tolist(), label=f"strict successes of {mine[0]['n']}", shrink=0.6)
    fig.suptitle(f"N = {n_robots}, {TASK}'s ranges, no noise or delay: successes (x mean arrival / oracle's)")
    return fig


# -- the study's part ----------------------------------------------------------------------------


def study_part(config, bar) -> list[dict]:
    return physics_map(
        config.physics_map_methods, config.physics_map_teams, config.physics_map_points, config.physics_map_targets, bar
    )


def write_media(out, config, results: list[dict], label=lambda m: m) -> None:
    for n in config.physics_map_teams:
        figure(results, n, label).savefig(out / f"fig_physics_map_n{n}.png", dpi=80)


def table(maps: list[dict], label=lambda m: m) -> str:
    """Per map: the cells held and lost, the arrival against the oracle's."""
    rows = [
        f"| {label(s['method'])} | {s['n_robots']} | {s['held']} of {s['cells']} | {s['lost']} of {s['cells']} | "
        + ("-" if s["arrival_vs_oracle"] is None else f"x{s['arrival_vs_oracle']:.2f}")
        + " |"
        for s in summary(maps)
    ]
    return "\n".join(["| method | N | cells held | cells lost | arrival x oracle |", "|---|---|---|---|---|", *rows])


def study_section(config, results: dict, label=lambda m: m) -> list[str]:
    return [
        "## Where in reach-random each method fails",
        "",
        f"Each method on a {config.physics_map_points} x {config.physics_map_points} grid of object mass x motor "
        f"no-load speed, log-spaced over `{TASK}`'s ranges, the first {config.physics_map_targets} of its test targets "
        "per cell, everything else nominal (no sensor noise, no delay), on the twin; a learned row runs the "
        f"controller the ladder runs on `{TASK}`. Held: cells where at least {HELD:.0%} succeed; lost: where none does. Arrival: the mean "
        "over the cells where both arrived, as a multiple of the oracle's. The known-physics bound is the oracle "
        "here, cell by cell. Alone: `cable-mj physics-map --out DIR`.",
        "",
        table(results["physics-map"], label),
        "",
        *[f"![successes over mass x motor speed, N = {n}](fig_physics_map_n{n}.png)" for n in config.physics_map_teams],
        "",
    ]
