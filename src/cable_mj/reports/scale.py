"""The shared controllers at scale, in MuJoCo: regular teams up to 100 robots, irregular layouts.

One controller serves every robot of any team (robot-frame inputs), so it can be put on teams
far larger than it was trained on (per-team methods run too, at their shipped team sizes). This part scores the shared GFS and the shared PPO network
on the standard test targets of regular teams (default N = 3, 5, 10, 25, 50, 100) and on random
irregular layouts (one layout and one target per episode, :func:`cable_mj.envs.target_sets.irregular_scenarios`),
all in MuJoCo (one compiled model per layout), with the wall time each evaluation took.

Run ``cable-mj scale --out renders/scale`` (markdown and JSON).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from tqdm import tqdm

from cable_mj.envs.rollout import run_episodes, summarize
from cable_mj.envs.target_sets import irregular_scenarios, scenario_set
from cable_mj.methods import load_policy
from cable_mj.physics.params import CableParams
from cable_mj.reports.parts import publish


def score(method: str, params: CableParams, targets, backend: str, layouts=None) -> dict:
    """One evaluation row: the summary, the layout kind and how long it took."""
    start = time.perf_counter()
    summary = summarize(run_episodes(params, load_policy(method, params), targets, backend=backend, layouts=layouts))
    return {
        "method": method,
        "layout": "regular" if layouts is None else "irregular",
        "n_robots": params.n_robots,
        "backend": backend,
        **summary,
        "wall_s": round(time.perf_counter() - start, 1),
    }


def run(methods, regular, irregular, backend: str = "mujoco", n_test: int = 100, seed: int = 0) -> list[dict]:
    """Every method on every regular team size and every irregular team size."""
    rows = []
    with tqdm(total=len(methods) * (len(regular) + len(irregular)), desc="scale", unit="eval", file=sys.stderr) as bar:
        for n in regular:
            params = CableParams(n_robots=n)
            for method in methods:
                rows.append(score(method, params, scenario_set(params, "test", n_test), backend))
                bar.update()
        for n in irregular:
            layouts, targets = irregular_scenarios(n, n_test, seed)
            params = CableParams(robot_positions=tuple(map(tuple, layouts[0])))
            for method in methods:
                rows.append(score(method, params, targets, backend, layouts=layouts))
                bar.update()
    return rows


def table(rows: list[dict]) -> str:
    """The rows as a markdown table."""

    def fmt(x, scale=1.0):
        return "—" if x is None else f"{x * scale:.2f}"

    lines = [
        "| method | layout | N | backend | success | arrive | broken | arrival mean / max (s) | mean cost (Eqn 2) | "
        "SSE max (cm) | mean abs dV (V) | ripple (V) | eval wall (s) |",
        "|" + "---|" * 13,
    ]
    lines += [
        f"| {r['method']} | {r['layout']} | {r['n_robots']} | {r['backend']} | {r['successes']}/{r['n']} | "
        f"{r['arrivals']}/{r['n']} | {r['broken']} | {fmt(r['mean_arrival_s'])} / {fmt(r['max_arrival_s'])} | "
        f"{fmt(r['mean_cost'])} | {fmt(r['max_sse_m'], 100)} | {fmt(r['mean_abs_dv_v'])} | "
        f"{fmt(r['mean_ripple_v'])} | {r['wall_s']:.0f} |"
        for r in rows
    ]
    return "\n".join(lines)


def report(methods, regular, irregular, backend: str, n_test: int, out: Path, command: str) -> None:
    """The table of :func:`run`, published in ``out``."""
    rows = run(methods, regular, irregular, backend, n_test)
    publish(out, "scale", command, f"Regenerate with `{command}`.\n\n{table(rows)}\n", rows)
