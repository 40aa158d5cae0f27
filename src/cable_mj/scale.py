"""The shared controllers at scale, in MuJoCo: regular teams up to 100 robots, irregular layouts.

One controller serves every robot of any team (robot-frame inputs), so it can be put on teams
far larger than it was trained on (per-team methods run too, at their shipped team sizes). This part scores the shared GFS and the shared PPO network
on the standard test targets of regular teams (default N = 3, 5, 10, 25, 50, 100) and on random
irregular layouts (one layout and one target per episode, :func:`cable_mj.scenarios.irregular_scenarios`),
all in MuJoCo (one compiled model per layout), with the wall time each evaluation took.

Run ``python -m cable_mj.scale --out renders/scale`` (markdown and JSON).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tqdm import tqdm

from cable_mj.params import CableParams
from cable_mj.parts import command_line, publish
from cable_mj.methods import load_policy
from cable_mj.rollout import run_episodes, summarize
from cable_mj.scenarios import irregular_scenarios, scenario_set



def score(method: str, params: CableParams, targets, backend: str, layouts=None) -> dict:
    """One evaluation row: the summary, the layout kind and how long it took."""
    start = time.perf_counter()
    summary = summarize(run_episodes(params, load_policy(method, params), targets, backend=backend, layouts=layouts))
    return {"method": method, "layout": "regular" if layouts is None else "irregular", "n_robots": params.n_robots,
            "backend": backend, **summary, "wall_s": round(time.perf_counter() - start, 1)}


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

    lines = ["| method | layout | N | backend | success | arrive | broken | arrival mean / max (s) | mean cost (Eqn 2) | "
             "SSE max (cm) | mean abs dV (V) | ripple (V) | eval wall (s) |", "|" + "---|" * 13]
    lines += [f"| {r['method']} | {r['layout']} | {r['n_robots']} | {r['backend']} | {r['successes']}/{r['n']} | "
              f"{r['arrivals']}/{r['n']} | {r['broken']} | {fmt(r['mean_arrival_s'])} / {fmt(r['max_arrival_s'])} | "
              f"{fmt(r['mean_cost'])} | {fmt(r['max_sse_m'], 100)} | {fmt(r['mean_abs_dv_v'])} | "
              f"{fmt(r['mean_ripple_v'])} | {r['wall_s']:.0f} |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cable_mj.scale", description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=["gfs-shared", "ppo-shared"],
                        help="shared controllers (a per-team method works at its shipped team sizes)")
    parser.add_argument("--regular", type=int, nargs="*", default=[3, 5, 10, 25, 50, 100], help="regular team sizes")
    parser.add_argument("--irregular", type=int, nargs="*", default=[3, 5, 8], help="irregular team sizes")
    parser.add_argument("--backend", choices=("mujoco", "twin"), default="mujoco")
    parser.add_argument("--n-test", type=int, default=100, help="test targets (and layouts) per team")
    parser.add_argument("--out", type=Path, required=True, help="folder for scale.md and scale.json")
    args = parser.parse_args(argv)
    rows = run(args.methods, args.regular, args.irregular, args.backend, args.n_test)
    command = command_line("cable_mj.scale", argv)
    text = f"Regenerate with `{command}`.\n\n{table(rows)}\n"
    publish(args.out, "scale", command, text, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
