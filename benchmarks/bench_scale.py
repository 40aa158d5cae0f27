"""How cost grows with the team size N: MuJoCo model build and closed-loop evaluation, one run.

For each N (regular teams): (a) ``build``: compiling the MJCF model (``model.build_model``),
the fastest of three; (b) ``mujoco``: ``run_episodes(backend="mujoco")`` of the shared GFS on B
test targets, per physics env-step; (c) ``twin``: the same on the analytic twin; (d)
``policy``: the shared GFS alone (all N robots' fuzzy inference for one control period),
per env-step. Each evaluation is warmed up at the same sizes first (JIT, thread pools) and is
the fastest of the timed repeats.

The last lines are the growth the issue asks for, measured in this run: each cost at the
largest N as a ratio to the smallest, and the exponent k of cost ~ N^k fitted over every N
(least squares in log-log). Not part of the test suite (tests/test_benchmarks.py only checks
that it runs).
"""

from __future__ import annotations

import argparse
import os
import platform

import mujoco
import numpy as np

import cable_mj  # noqa: F401
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import scenario_set
from cable_mj.methods import load_policy
from cable_mj.physics.model import build_model
from cable_mj.physics.params import CableParams

from timing import fastest  # benchmarks/timing.py, beside this script

#: (team sizes, test targets, episode horizon s, repeats): full run, then --quick.
SIZES = {False: ((3, 5, 10, 25, 50, 100), 32, 0.5, 3), True: ((3, 10, 30), 8, 0.1, 2)}


def measure(n: int, batch: int, horizon: float, repeats: int) -> dict:
    """Per-N costs: build (s), mujoco / twin evaluation and policy (µs per physics env-step)."""
    params = CableParams(n_robots=n).with_episode(horizon)
    targets = scenario_set(params, "test", batch)
    policy = load_policy("gfs-shared", params)
    steps = batch * params.n_physics_steps
    out = {"n": n, "build_s": fastest(lambda: build_model(params), repeats)}
    for backend in ("mujoco", "twin"):
        run_episodes(params.with_episode(2 * params.control_period), policy, targets, backend=backend)
        seconds = fastest(lambda backend=backend: run_episodes(params, policy, targets, backend=backend), repeats)
        out[f"{backend}_us"] = 1e6 * seconds / steps
    inputs = np.random.default_rng(0).uniform(-1, 1, (batch, n, 4))
    policy(inputs)
    out["policy_us"] = 1e6 * fastest(lambda: policy(inputs), repeats) / (batch * params.substeps)
    return out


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
