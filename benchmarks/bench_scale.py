"""How cost grows with the team size N: MuJoCo model build and closed-loop evaluation, one run.

For each N (regular teams): (a) ``build``: compiling the MJCF model (``model.build_model``),
the fastest of three; (b) ``mujoco``: ``run_episodes(backend="mujoco")`` of the shared GFS on B
test targets, per physics env-step (counted to each episode's own end: a broken cable ends one
early); (c) ``twin``: the same on the analytic twin; (d) ``policy``: the shared GFS alone (all N
robots' fuzzy inference for one control period), per env-step. Each evaluation is warmed up at
the same sizes first (JIT, thread pools) and is the fastest of the timed repeats.

Up to 100 robots a team is the standard system; a larger one is :func:`team_system`'s, on a wider
circle with softer cables. The last lines are the growth the issue asks for, measured in this
run: each cost at the largest N as a ratio to the smallest, and the exponent k of cost ~ N^k
fitted over every N (least squares in log-log). Before them, whole 20 s episodes of the shared
GFS on the twin, with env-steps/s, strict successes and the process's memory: 64 teams of
N = 100 side by side, and one team of N = 1000 on 8 test targets (8 teams of 100 and 2 of
300 x 0.5 s with --quick). Not part of the test suite (tests/test_benchmarks.py only checks
that it runs).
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
from cable_mj.physics.params import MIN_ROBOT_SPACING, CableParams

from timing import fastest, resident_mib  # benchmarks/timing.py, beside this script

#: (team sizes, test targets, episode horizon s, repeats): full run, then --quick.
SIZES = {False: ((3, 5, 10, 25, 50, 100, 1000), 32, 0.5, 3), True: ((3, 10, 300), 8, 0.1, 2)}
#: Whole-episode rows, (team size, teams, episode s or None for the task's whole episode): full run, --quick.
WHOLE_EPISODES = {False: ((100, 64, None), (1000, 8, None)), True: ((100, 8, 0.5), (300, 2, 0.5))}
#: Largest team of the standard system (a 0.5 m circle); :func:`team_system` spreads larger ones.
STANDARD_MAX = 100


def team_system(n: int) -> CableParams:
    """The system of a team of ``n``: the standard one up to :data:`STANDARD_MAX` robots. A larger
    team stands on a circle 25 % wider than ``n`` robots :data:`MIN_ROBOT_SPACING` apart need, each
    cable longer by the extra radius (every reel starts where it does at 0.5 m) and
    ``STANDARD_MAX / n`` as stiff, breaking at the same tension: ``n`` x stiffness, so the
    object's ringing and the 1 ms step's stability, stay those of a hundred robots (at today's
    stiffness a thousand cables ring the object at ~350 Hz, past what a 1 ms step integrates)."""
    base = CableParams(n_robots=min(n, STANDARD_MAX))
    if n <= STANDARD_MAX:
        return base
    radius = max(base.radius, 1.25 * n * MIN_ROBOT_SPACING / (2 * np.pi))
    extra, soft = radius - base.radius, STANDARD_MAX / n
    return base.replace(
        n_robots=n,
        radius=radius,
        stiffness=base.stiffness * soft,
        rest_length=base.rest_length + extra,
        initial_cable_length=base.initial_cable_length + extra,
        break_length=base.rest_length + extra + (base.break_length - base.rest_length) / soft,
    )


def targets_for(params: CableParams, count: int) -> np.ndarray:
    """The standard test targets: the 0.5 m table's for a spread team too, so every N is asked the same."""
    return scenario_set(team_system(min(params.n_robots, STANDARD_MAX)), "test", count)


def measure(n: int, batch: int, horizon: float, repeats: int) -> dict:
    """Per-N costs: build (s), mujoco / twin evaluation and policy (µs per physics env-step)."""
    params = team_system(n).with_episode(horizon)
    targets = targets_for(params, batch)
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


def whole_episodes(n: int, teams: int, horizon: float | None) -> str:
    """One timed run of ``teams`` test episodes of N = ``n`` with the shared GFS on the twin (the
    JIT is warm from the per-N rows): env-steps/s, strict successes, memory."""
    params = team_system(n)
    params = params if horizon is None else params.with_episode(horizon)
    targets = targets_for(params, teams)
    policy = load_policy("gfs-shared", params)
    before, _ = resident_mib()
    start = time.perf_counter()
    episodes = run_episodes(params, policy, targets, backend="twin")
    seconds = time.perf_counter() - start
    steps = env_steps(episodes, params)
    after, peak = resident_mib()
    return (
        f"{teams} team{'s' * (teams > 1)} of N = {n} x {params.episode_s:g} s (shared GFS, twin): {steps:,} "
        f"env-steps in {seconds:.2f} s = {steps / seconds:,.0f} env-steps/s; {int(episodes.success.sum())}/{teams} "
        f"strict successes; RSS {before:.0f} MiB before the run, {after:.0f} MiB after, process peak {peak:.0f} MiB"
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
    for row in WHOLE_EPISODES[args.quick]:
        print(whole_episodes(*row))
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
