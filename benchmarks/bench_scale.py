"""How cost grows with the team size N: MuJoCo model build and closed-loop evaluation, one run.

For each N (regular teams): (a) ``build``: compiling the MJCF model (``model.build_model``),
the fastest of three; (b) ``mujoco``: ``run_episodes(backend="mujoco")`` of the shared GFS on B
test targets, per physics env-step (counted to each episode's own end: a broken cable ends one
early); (c) ``twin``: the same on the analytic twin; (d) ``policy``: the shared GFS alone (all N
robots' fuzzy inference for one control period), per env-step. Each evaluation is warmed up at
the same sizes first (JIT, thread pools) and is the fastest of the timed repeats.

The last lines are the growth the issue asks for, measured in this run: each cost at the
largest N as a ratio to the smallest, and the exponent k of cost ~ N^k fitted over every N
(least squares in log-log). Before them, many teams of the largest size side by side: the
shared GFS on 64 test episodes of N = 100 (8 x 0.5 s with --quick) on the twin, whole episodes,
with env-steps/s, strict successes and the process's memory. Not part of the test suite
(tests/test_benchmarks.py only checks that it runs).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import mujoco
import numpy as np

import cable_mj  # noqa: F401
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import scenario_set
from cable_mj.methods import load_policy
from cable_mj.physics.model import build_model
from cable_mj.physics.params import MAX_ROBOTS, CableParams

from timing import fastest, resident_mib  # benchmarks/timing.py, beside this script

#: (team sizes, test targets, episode horizon s, repeats): full run, then --quick.
SIZES = {False: ((3, 5, 10, 25, 50, 100), 32, 0.5, 3), True: ((3, 10, 30), 8, 0.1, 2)}
#: (teams, episode s or None for the task's whole episode) of the many-teams row: full run, --quick.
MANY_TEAMS = {False: (64, None), True: (8, 0.5)}


def measure(n: int, batch: int, horizon: float, repeats: int) -> dict:
    """Per-N costs: build (s), mujoco / twin evaluation and policy (µs per physics env-step)."""
    params = CableParams(n_robots=n).with_episode(horizon)
    targets = scenario_set(params, "test", batch)
    policy = load_policy("gfs-shared", params)
    out = {"n": n, "build_s": fastest(lambda: build_model(params), repeats)}
    for backend in ("mujoco", "twin"):
        run_episodes(params.with_episode(2 * params.control_period), policy, targets, backend=backend)
        ran = []
        seconds = fastest(lambda b=backend, r=ran: r.append(run_episodes(params, policy, targets, backend=b)), repeats)
        out[f"{backend}_us"] = 1e6 * seconds / env_steps(ran[-1], params)
    inputs = np.random.default_rng(0).uniform(-1, 1, (batch, n, 4))
    policy(inputs)
    out["policy_us"] = 1e6 * fastest(lambda: policy(inputs), repeats) / (batch * params.substeps)
    return out


def many_teams(teams: int, horizon: float | None) -> str:
    """One timed run of ``teams`` test episodes of N = MAX_ROBOTS with the shared GFS on the twin
    (the JIT is warm from the per-N rows): env-steps/s, strict successes, memory."""
    params = CableParams(n_robots=MAX_ROBOTS)
    params = params if horizon is None else params.with_episode(horizon)
    targets = scenario_set(params, "test", teams)
    policy = load_policy("gfs-shared", params)
    before, _ = resident_mib()
    start = time.perf_counter()
    episodes = run_episodes(params, policy, targets, backend="twin")
    seconds = time.perf_counter() - start
    steps = env_steps(episodes, params)
    after, peak = resident_mib()
    return (
        f"{teams} teams of N = {MAX_ROBOTS} x {params.episode_s:g} s (shared GFS, twin): {steps:,} env-steps "
        f"in {seconds:.2f} s = {steps / seconds:,.0f} env-steps/s; {int(episodes.success.sum())}/{teams} strict "
        f"successes; RSS {before:.0f} MiB before the run, {after:.0f} MiB after, process peak {peak:.0f} MiB"
    )


def env_steps(episodes, params: CableParams) -> int:
    """Physics env-steps the episodes ran, each to its own end (a broken cable ends one early)."""
    return int(np.rint(episodes.t_end / params.timestep).sum())


def exponent(ns: np.ndarray, cost: np.ndarray) -> float:
    """k of cost ~ N^k, least squares over log N."""
    return float(np.polyfit(np.log(ns), np.log(cost), 1)[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="three small teams, short horizons")
    args = parser.parse_args()
    teams, batch, horizon, repeats = SIZES[args.quick]
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f}; mujoco {mujoco.__version__}; shared GFS, "
        f"{batch} test targets x {horizon:g} s per N"
    )
    build_model(CableParams())  # the first build loads MuJoCo's compiler: not a cost of any N
    rows = [measure(n, batch, horizon, repeats) for n in teams]
    print(f"{'N':>4} {'build (ms)':>11} {'mujoco (us/step)':>17} {'twin (us/step)':>15} {'policy (us/step)':>17}")
    for r in rows:
        print(
            f"{r['n']:>4} {1e3 * r['build_s']:>11.2f} {r['mujoco_us']:>17.3f} {r['twin_us']:>15.4f} "
            f"{r['policy_us']:>17.4f}"
        )
    print(many_teams(*MANY_TEAMS[args.quick]))
    ns = np.array([r["n"] for r in rows], dtype=float)
    small, large = rows[0], rows[-1]
    print(f"team size ratio: {large['n'] / small['n']:.1f}x (N = {large['n']} vs {small['n']})")
    for key, name in (
        ("build_s", "build"),
        ("mujoco_us", "mujoco_eval"),
        ("twin_us", "twin_eval"),
        ("policy_us", "policy"),
    ):
        cost = np.array([r[key] for r in rows])
        print(
            f"{name}_growth: cost ~ N^{exponent(ns, cost):.2f}, N = {large['n']} vs {small['n']}: "
            f"{large[key] / small[key]:.1f}x"
        )


if __name__ == "__main__":
    main()
