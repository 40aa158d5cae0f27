"""The difficulty ladder, measured: every method on every level and team, on each level's
standard test episodes (:func:`cable_mj.envs.tasks.standard_episodes`: 100 targets, the level's
seeded draws of physics, delay and noise), scored by :func:`cable_mj.envs.rollout.summarize`.

Rows: the hand-written ``baseline``, the GA's ``knowledge-seed``, every learned method of the
registry (:func:`cable_mj.methods.registry`, so a method registered there, or by a plugin, is a row here too),
the decentralised ``bound`` and the centralised ``oracle``. A learned row ``METHOD`` runs, on each level, the shipped
controller for that level (:func:`cable_mj.methods.controller_for`: trained on the level, else
on reach-random, else on reach; the cell records which); a row ``METHOD@TASK`` runs the
controller trained on TASK on every level (``gfs-shared@reach-random``: one controller for
the whole ladder). A learned controller sees only its robots' inputs, never the draws::

    cable-mj ladder                                # the default rows x level x N in {3, 5}, twin
    cable-mj ladder --backend mujoco --count 10    # MuJoCo spot checks
    cable-mj ladder --json runs/ladder.json        # the rows, for the study
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cable_mj import methods
from cable_mj.envs.rollout import run_episodes, summarize
from cable_mj.envs.tasks import LADDER, get_task, standard_episodes
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import shipped_path
from cable_mj.methods import controller_for, load_policy

TEAMS = (3, 5)


def default_rows(teams=TEAMS) -> tuple[str, ...]:
    """Every method of the registry (learned ones per level), then ``METHOD@reach-random`` for
    each learned method with a reach-random controller shipped for every team and a reach one
    (without one, its own row runs the reach-random controller everywhere already), then the
    references (the decentralised bound) and the centralised ones."""
    registry = methods.registry()
    rows = [m for m in methods.names(ladder=True, reference=False) if registry[m].kind != methods.CENTRALISED]
    randomised = [
        f"{m}@reach-random"
        for m in rows
        if registry[m].takes_file
        and all(registry[m].shipped_file(n, t).exists() for n in teams for t in ("reach-random", "reach"))
    ]
    return (*rows, *randomised, *methods.names(ladder=True, reference=True), *methods.names(kind=methods.CENTRALISED))


#: The default rows (see :func:`default_rows`).
METHODS = default_rows()


def parse_row(row: str) -> tuple[str, str | None]:
    """``"gfs"`` -> ("gfs", None: per level); ``"gfs-shared@reach-random"`` -> (method, task)."""
    method, _, trained_on = row.partition("@")
    known = methods.registry()
    if method not in known or (trained_on and not known[method].takes_file):
        raise CableMJError(
            f"unknown ladder row {row!r}; expected one of {', '.join(known)} or METHOD@TASK "
            "(a method with controller files)"
        )
    if trained_on:
        get_task(trained_on)
    return method, trained_on or None


def cell_controller(row: str, level: str, n_robots: int) -> tuple[str | None, str | None]:
    """(controller file name, task it was trained on) that ``row`` runs on ``level`` (None, None
    for a method without a file)."""
    method, trained_on = parse_row(row)
    if not methods.get(method).takes_file:
        return None, None
    if trained_on is not None:
        path = methods.get(method).shipped_file(n_robots, trained_on)
        if not path.exists():
            raise CableMJError(f"ladder row {row!r}: controllers/{path.name} is not shipped")
        return path.name, trained_on
    path, trained_on = controller_for(method, n_robots, level)
    return path.name, trained_on


def measure(
    row: str,
    level: str,
    n_robots: int,
    backend: str = "twin",
    count: int | None = None,
    threads: int | None = None,
    arrival_times: bool = False,
    controller: Path | None = None,
) -> dict:
    """One cell of the ladder: ``row`` on ``level``'s standard test episodes for N robots (with
    each episode's arrival time, None if it never arrived, when ``arrival_times``), running the
    file ``controller`` in place of the shipped one when given (its task recorded as None)."""
    method, _ = parse_row(row)
    task = get_task(level)
    params = task.params(n_robots=n_robots)
    targets, draw = standard_episodes(task, params, "test", count)
    if controller is None:
        name, trained_on = cell_controller(row, level, n_robots)
        path = None if name is None else shipped_path(name)
    else:
        path, name, trained_on = controller, controller.name, None
    policy = load_policy(method, params, path, task=level)
    start, cpu = time.perf_counter(), time.process_time()
    episodes = run_episodes(params, policy, targets, backend=backend, threads=threads, **draw.episode_kwargs())
    cell = {
        "method": row,
        "level": level,
        "n_robots": n_robots,
        "backend": backend,
        "controller": name,
        "trained_on": trained_on,
        **summarize(episodes),
        "wall_s": round(time.perf_counter() - start, 2),
        "cpu_s": round(time.process_time() - cpu, 2),
    }
    if arrival_times:
        cell["arrival_times"] = [None if np.isnan(t) else float(t) for t in episodes.arrival_time]
    return cell


def ladder(
    methods=METHODS,
    levels=LADDER,
    teams=TEAMS,
    backend: str = "twin",
    count: int | None = None,
    threads: int | None = None,
    progress: bool = True,
) -> list[dict]:
    """Every cell, teams x levels x rows, in that order. Rows that run the same controller on a
    level (``gfs-shared`` and ``gfs-shared@reach-random`` on reach-random) are scored once."""
    for row in methods:
        parse_row(row)
    for level in levels:
        get_task(level)
    cells = [(m, lv, n) for n in teams for lv in levels for m in methods]
    done: dict = {}
    rows = []
    for m, lv, n in tqdm(cells, disable=not progress, file=sys.stderr, unit="cell", desc=f"ladder ({backend})"):
        key = (parse_row(m)[0], cell_controller(m, lv, n)[0], lv, n)
        if key not in done:
            done[key] = measure(m, lv, n, backend, count, threads)
        rows.append({**done[key], "method": m})
    return rows


def arrival_ratios(rows: list[dict]) -> list[dict]:
    """Each row with ``arrival_vs_oracle``: its mean arrival time over the oracle's on the same
    level and team (None where either is missing)."""
    oracle = {(r["level"], r["n_robots"]): r["mean_arrival_s"] for r in rows if r["method"] == "oracle"}
    out = []
    for r in rows:
        ref = oracle.get((r["level"], r["n_robots"]))
        ratio = r["mean_arrival_s"] / ref if ref and r["mean_arrival_s"] is not None else None
        out.append({**r, "arrival_vs_oracle": None if ratio is None else round(ratio, 3)})
    return out


#: How a cell marks a controller scored on a level it was not trained on.
MARKS = {"reach-random": "†", "reach": "‡"}
LEGEND = "† the controller trained on reach-random (none shipped for this level); ‡ the one trained on reach"


def mark(cell: dict) -> str:
    """The cell's mark when its controller was trained on another task than the level ("" if not)."""
    method, fixed = parse_row(cell["method"])
    trained_on = cell.get("trained_on")
    if fixed is not None or trained_on in (None, cell["level"]):
        return ""
    return MARKS.get(trained_on, f" ({trained_on})")


def _fmt(x, digits=2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def success_cell(c: dict) -> str:
    return f"{c['successes']}/{c['n']}{mark(c)} ({_fmt(c['mean_arrival_s'])} s, x{_fmt(c.get('arrival_vs_oracle'))})"


def effort_cell(c: dict) -> str:
    return f"{_fmt(c['mean_energy_j'], 0)} / {_fmt(c['mean_abs_dv_v'], 3)} / {_fmt(c['mean_ripple_v'], 3)}"


def tables(rows: list[dict], labels: dict | None = None) -> list[tuple[int, str, str]]:
    """Per team: (N, success table, effort table), method x level (markdown). Success cells:
    strict successes / n, mean arrival s and its ratio to the oracle's; effort cells: energy J
    / mean |dV| V per period / ripple V over the last second."""
    rows, labels = arrival_ratios(rows), labels or {}
    out = []
    for n in sorted({r["n_robots"] for r in rows}):
        mine = [r for r in rows if r["n_robots"] == n]
        levels = list(dict.fromkeys(r["level"] for r in mine))
        methods = list(dict.fromkeys(r["method"] for r in mine))
        cell = {(r["method"], r["level"]): r for r in mine}
        head = "| method | " + " | ".join(levels) + " |\n|---|" + "---|" * len(levels)
        made = []
        for fmt in (success_cell, effort_cell):
            body = [f"| {labels.get(m, m)} | " + " | ".join(fmt(cell[m, lv]) for lv in levels) + " |" for m in methods]
            made.append("\n".join([head, *body]))
        out.append((n, *made))
    return out


def markdown(rows: list[dict]) -> str:
    out = []
    for n, success, effort in tables(rows):
        out += [
            f"N = {n}: strict successes / n (mean arrival s, x oracle)\n",
            success,
            f"\nN = {n}: effort: energy J / mean |dV| V / ripple V\n",
            effort,
            "",
        ]
    if any(mark(r) for r in rows):
        out.append(LEGEND)
    return "\n".join(out)
