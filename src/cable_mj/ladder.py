"""The difficulty ladder, measured: every method on every level and team, on each level's
standard test episodes (:func:`cable_mj.tasks.standard_episodes`: 100 targets, the level's
seeded draws of physics, delay and noise), scored by :func:`cable_mj.rollout.summarize`.

Methods: the hand-written ``baseline``, the GA's knowledge ``seed`` (the hand-written fuzzy
system every GA run starts from, :func:`cable_mj.gfs.knowledge_seed`), the shipped learned
controllers (``gfs``, ``gfs-shared``, ``qlearn``) and the centralised ``oracle``. A learned
controller is loaded for the level's nominal system (it never sees the per-episode draws)::

    python -m cable_mj.ladder                                # every method x level x N in {3, 5}, twin
    python -m cable_mj.ladder --backend mujoco --count 10    # MuJoCo spot checks
    python -m cable_mj.ladder --json runs/ladder.json        # the rows, for the study
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numba
from tqdm import tqdm

from cable_mj.outputs import OutputFile, claim
from cable_mj.backends import BACKENDS
from cable_mj.errors import CableMJError
from cable_mj.params import CableParams
from cable_mj.rollout import run_episodes, summarize
from cable_mj.tasks import TASKS, get_task, standard_episodes

METHODS = ("baseline", "seed", "gfs", "gfs-shared", "qlearn", "oracle")
TEAMS = (3, 5)


def method_policy(method: str, params: CableParams):
    """The policy ``method`` runs on a level whose nominal system is ``params``."""
    if method == "oracle":
        from cable_mj.oracle import oracle_policy

        return oracle_policy(params)
    if method == "seed":
        from cable_mj import fuzzy
        from cable_mj.gfs import knowledge_seed

        return fuzzy.team_policy(knowledge_seed(params)[None], params, "world", name="seed")
    from cable_mj.methods import load_policy

    return load_policy(method, params)


def measure(method: str, level: str, n_robots: int, backend: str = "twin", count: int | None = None,
            threads: int | None = None) -> dict:
    """One cell of the ladder: ``method`` on ``level``'s standard test episodes for N robots."""
    task = get_task(level)
    params = task.params(n_robots=n_robots)
    targets, draw = standard_episodes(task, params, "test", count)
    policy = method_policy(method, params)
    start, cpu = time.perf_counter(), time.process_time()
    episodes = run_episodes(params, policy, targets, backend=backend, threads=threads, **draw.episode_kwargs())
    return {"method": method, "level": level, "n_robots": n_robots, "backend": backend, **summarize(episodes),
            "wall_s": round(time.perf_counter() - start, 2), "cpu_s": round(time.process_time() - cpu, 2)}


def ladder(methods=METHODS, levels=tuple(TASKS), teams=TEAMS, backend: str = "twin", count: int | None = None,
           threads: int | None = None, progress: bool = True) -> list[dict]:
    """Every cell, methods x levels x teams, in that order."""
    for name in methods:
        if name not in METHODS:
            raise CableMJError(f"unknown ladder method {name!r}; expected one of {METHODS}")
    cells = [(m, lv, n) for n in teams for lv in levels for m in methods]
    for _, lv, _ in cells:
        get_task(lv)
    bar = tqdm(cells, disable=not progress, file=sys.stderr, unit="cell", desc=f"ladder ({backend})")
    return [measure(m, lv, n, backend, count, threads) for m, lv, n in bar]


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


def markdown(rows: list[dict]) -> str:
    """Per team: a success table (strict successes / n, mean arrival s and its ratio to the
    oracle's) and an effort table (energy J, mean |dV| V per period, ripple V), method x level."""
    rows = arrival_ratios(rows)
    out = []
    for n in sorted({r["n_robots"] for r in rows}):
        mine = [r for r in rows if r["n_robots"] == n]
        levels = list(dict.fromkeys(r["level"] for r in mine))
        methods = list(dict.fromkeys(r["method"] for r in mine))
        cell = {(r["method"], r["level"]): r for r in mine}
        head = "| method | " + " | ".join(levels) + " |\n|---|" + "---|" * len(levels)

        def fmt(x, digits=2):
            return "-" if x is None else f"{x:.{digits}f}"

        out.append(f"N = {n}: strict successes / n (mean arrival s, x oracle)\n\n{head}")
        for m in methods:
            out.append(f"| {m} | " + " | ".join(
                f"{c['successes']}/{c['n']} ({fmt(c['mean_arrival_s'])} s, x{fmt(c['arrival_vs_oracle'])})"
                for c in (cell[m, lv] for lv in levels)) + " |")
        out.append(f"\nN = {n}: effort: energy J / mean |dV| V / ripple V\n\n{head}")
        for m in methods:
            out.append(f"| {m} | " + " | ".join(
                f"{fmt(c['mean_energy_j'], 0)} / {fmt(c['mean_abs_dv_v'], 3)} / {fmt(c['mean_ripple_v'], 3)}"
                for c in (cell[m, lv] for lv in levels)) + " |")
        out.append("")
    return "\n".join(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cable_mj.ladder", description=__doc__.split("\n\n")[0])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--levels", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--robots", nargs="+", type=int, default=list(TEAMS))
    parser.add_argument("--backend", choices=tuple(BACKENDS), default="twin")
    parser.add_argument("--count", type=int, default=None, help="test episodes per cell (default: all 100)")
    parser.add_argument("--threads", type=int, default=1, help="numba threads (default 1)")
    parser.add_argument("--json", default=None, help="write the rows here")
    args = parser.parse_args(argv)
    try:
        if args.count is not None and args.count < 1:
            raise CableMJError(f"--count must be >= 1, got {args.count}")
        out = OutputFile(args.json, "--json output") if args.json else None
        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
        with claim(out):
            rows = ladder(args.methods, args.levels, args.robots, args.backend, args.count, args.threads)
            print(markdown(rows))
            if out is not None:
                out.write_text(json.dumps(arrival_ratios(rows), indent=1) + "\n")
    except CableMJError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
