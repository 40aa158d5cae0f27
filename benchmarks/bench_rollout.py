"""Closed-loop throughput at N = 5, in physics env-steps per second, every path measured in one run.

(a) ``python_loop``: a plain Python loop over the dm_control environment
    (``cable_mj.envs.suite.load("cable5", "reach")``), one episode at a time, the baseline controller
    fed the task's ``inputs`` observation;
(b) ``run_episodes(backend="mujoco")`` (``mujoco.rollout``) on 1 thread and on every core;
(c) ``run_episodes(backend="twin")`` on 1 thread and on every core, then on every core in the
    compiled closed loop (``compiled=True``, :mod:`cable_mj.envs.compiled`), and both ways again
    with each shipped learned controller of :data:`LEARNED` in place of the baseline (the GFS,
    PPO's actor, Q-learning's networks: ``controllers/gfs5.json``, ``ppo5.json``, ``qlearn5.json``);
(d) ``run_episodes(backend="warp")``: MuJoCo Warp, one world per episode, on Warp's default device
    (the CPU here, the GPU where there is one; ``--warp-worlds`` sets the batch), where the
    ``warp`` extra is installed;
(e) ``vector_env``: ``gymnasium.make_vec("cable_mj/Reach5-v0", num_envs=4096,
    vectorization_mode="vector_entry_point")`` stepped with fixed voltages.

Slow paths run a shorter horizon; every figure is normalised to env-steps/s and is the fastest
of three timed runs. Also reports the twin's floating-point rate against the machine's peak and
(full run) the peak RSS of a 1000-episode twin evaluation in a fresh process. The last lines are
the ratios the project tracks: ``twin_vs_dm_control_loop``, ``twin_vs_mujoco_rollout`` (twin vs
mujoco.rollout, each on all threads), the same for the compiled loop,
``vector_env_vs_dm_control_loop`` and ``compiled_closed_loop_vs_vector_env`` (a closed loop
against the open-loop vector env's physics). numba's build of each compiled loop is timed
apart, in the warm-up. Not part of the test suite (tests/test_benchmarks.py only checks that it
runs).

``--profile`` prints instead where a control period's time goes in the twin's closed loop, for
the baseline and the shipped GFS (N = 5, 4096 episodes): the physics kernels, the observations,
the policy and the rest (the Python between them: the motor command line, checks, scoring), per
period and as shares, from one run under ``cProfile`` (which slows the Python parts a little,
so the shares lean towards them; the kernels are single calls and are timed as they are).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import subprocess
import sys
import time

import gymnasium
import mujoco
import numpy as np

import cable_mj  # noqa: F401  (registers the Gymnasium ids)
from cable_mj.envs import suite
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import sample_targets
from cable_mj.methods import load_policy
from cable_mj.physics.params import CableParams

from timing import fastest, profiled, resident_mib  # benchmarks/timing.py, beside this script

N_ROBOTS = 5
#: (episodes, horizon s) per measurement: full run, then --quick.
SIZES = {
    "python_loop": ((4, 1.0), (2, 0.4)),
    "mujoco": ((4096, 0.2), (1024, 0.1)),
    "twin": ((4096, 4.0), (4096, 1.0)),
    "warp": ((1024, 0.5), (64, 0.1)),
    "vector_env": ((4096, 4.0), (4096, 1.0)),
}
#: Timed runs per measurement; the fastest counts.
REPEATS = 3


def best_rate(run, steps: int, repeats: int) -> float:
    """``steps`` / the fastest of ``repeats`` timed calls of ``run()``."""
    return steps / fastest(run, repeats)


def python_loop(params: CableParams, targets: np.ndarray, repeats: int) -> float:
    """Env-steps/s of the plain Python loop (a) over ``targets``, one dm_control episode after another."""
    env = suite.load("cable5", "reach", task_kwargs={"targets": targets.tolist(), "time_limit": params.episode_s})
    policy = baseline_policy(params)

    def run():
        for _ in targets:
            step = env.reset()
            while not step.last():
                step = env.step(policy(step.observation["inputs"][None])[0])

    return best_rate(run, len(targets) * params.n_physics_steps, repeats)


#: Seconds the first call of each compiled closed loop took (numba building it), by row.
BUILD_S: dict[str, float] = {}


def evaluator(params: CableParams, targets: np.ndarray, repeats: int, method: str = "baseline", **kwargs) -> float:
    """Env-steps/s of ``run_episodes`` with ``method``'s shipped controller, after a two-period
    warm-up at the same batch size (JIT caches, thread pools, a compiled loop's build)."""
    policy = load_policy(method, params)
    start = time.perf_counter()
    run_episodes(params.with_episode(2 * params.control_period), policy, targets, **kwargs)
    if kwargs.get("compiled"):
        BUILD_S[method] = time.perf_counter() - start
    return best_rate(
        lambda: run_episodes(params, policy, targets, **kwargs), len(targets) * params.n_physics_steps, repeats
    )


def vector_env(params: CableParams, targets: np.ndarray, repeats: int) -> float:
    """Physics env-steps/s of the Gymnasium vector env, ``len(targets)`` envs, fixed voltages."""
    envs = gymnasium.make_vec("cable_mj/Reach5-v0", num_envs=len(targets), vectorization_mode="vector_entry_point")
    volts = np.full((len(targets), params.n_robots), params.hold_voltage)
    envs.reset(seed=0)
    envs.step(volts)
    periods = params.n_control_steps

    def run():
        for _ in range(periods):
            envs.step(volts)

    try:
        return best_rate(run, len(targets) * periods * params.substeps, repeats)
    finally:
        envs.close()


def twin_flops_per_step(n: int) -> int:
    """Floating-point operations of one twin physics step plus its scoring, counted from
    ``kernels._advance_chunk`` (compares, min/max and selects not counted; sqrt and division
    count as one each). Per cable: tension 3, object force 6, motor force 4, free acceleration 1,
    travel stop (both sides evaluated) 20, implicit update 4, electrical power 6, next geometry 8;
    per step: table force 2, object update 8, distance 6, scoring 8."""
    return n * (3 + 6 + 4 + 1 + 20 + 4 + 6 + 8) + 2 + 8 + 6 + 8


def machine_peak_flops() -> tuple[float, float, float]:
    """(clock Hz, scalar peak, SIMD peak) in double-precision flop/s over all cores, assuming two FMA
    units per core (as on recent Xeons): scalar = 4 flop/cycle, SIMD = 4 x vector width."""
    mhz, flags = 0.0, ""
    with open("/proc/cpuinfo") as fh:
        for line in fh:
            if line.startswith("cpu MHz") and not mhz:
                mhz = float(line.split(":")[1])
            elif line.startswith("flags") and not flags:
                flags = line
    lanes = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    cores, hz = os.cpu_count(), mhz * 1e6
    return hz, cores * hz * 4, cores * hz * 4 * lanes


def peak_rss_child(batch: int) -> None:
    """Run one full ``batch``-episode twin evaluation; print the RSS before it and the process's peak (MiB)."""
    params = CableParams(n_robots=N_ROBOTS)
    targets = sample_targets(params, batch, seed=1)
    before, _ = resident_mib()
    run_episodes(params, baseline_policy(params), targets, backend="twin")
    _, peak = resident_mib()
    print(f"{before:.0f} {peak:.0f}")


def peak_rss(batch: int) -> tuple[float, float]:
    out = subprocess.run(
        [sys.executable, __file__, "--rss-child", str(batch)],
        check=True,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    ).stdout
    before, peak = out.split()
    return float(before), float(peak)


def warp_device() -> str | None:
    """The device the warp backend runs on, or None without the ``warp`` extra."""
    if importlib.util.find_spec("mujoco_warp") is None:
        return None
    from cable_mj.physics.backends.warp import import_warp

    return str(import_warp()[0].get_device())


def warp_setup_s(rows: list) -> float:
    """Seconds of a warp run of one control period at the measured batch: what each run pays
    before it steps (model upload and graph capture), beyond one period of physics."""
    _, _, episodes, _ = next(row for row in rows if row[0] == "warp")
    params = CableParams(n_robots=N_ROBOTS)
    targets = sample_targets(params, episodes, seed=1)
    short = params.with_episode(params.control_period)
    start = time.perf_counter()
    run_episodes(short, baseline_policy(params), targets, backend="warp")
    return time.perf_counter() - start


#: The shipped N = 5 controllers the closed-loop rows run besides the hand rule, each both ways.
LEARNED = ("gfs", "ppo", "qlearn")


def measure(quick: bool, warp: bool, warp_worlds: int | None) -> list[tuple[str, float, int, float]]:
    """(name, env-steps/s, episodes, horizon s) of every path, each at its size from SIZES; the
    warp row only if ``warp``."""
    base = CableParams(n_robots=N_ROBOTS)
    paths = [
        ("python_loop", "python_loop", python_loop),
        ("mujoco_1_thread", "mujoco", lambda *a: evaluator(*a, backend="mujoco", threads=1)),
        ("mujoco_all_threads", "mujoco", lambda *a: evaluator(*a, backend="mujoco")),
        ("twin_1_thread", "twin", lambda *a: evaluator(*a, backend="twin", threads=1)),
        ("twin", "twin", lambda *a: evaluator(*a, backend="twin")),
        ("twin_compiled", "twin", lambda *a: evaluator(*a, backend="twin", compiled=True)),
    ]
    for method in LEARNED:
        paths += [
            (f"twin_{method}", "twin", lambda *a, m=method: evaluator(*a, m, backend="twin")),
            (f"twin_{method}_compiled", "twin", lambda *a, m=method: evaluator(*a, m, backend="twin", compiled=True)),
        ]
    paths += [("warp", "warp", lambda *a: evaluator(*a, backend="warp"))] if warp else []
    paths += [("vector_env", "vector_env", vector_env)]
    rows = []
    for name, size, run in paths:
        episodes, horizon = SIZES[size][quick]
        if name == "warp" and warp_worlds:
            episodes = warp_worlds
        rate = run(base.with_episode(horizon), sample_targets(base, episodes, seed=1), REPEATS)
        rows.append((name, rate, episodes, horizon))
    return rows


#: The controllers ``--profile`` splits a period of: the hand rule and the shipped GFS.
PROFILED = ("baseline", "gfs")


def period_split(method: str, episodes: int, horizon_s: float) -> dict[str, float]:
    """Seconds per control period of ``method``'s twin closed loop at ``episodes`` episodes: in
    the physics kernels (:mod:`cable_mj.physics.kernels` but ``observe``), the observations
    (``BatchEnv.observe``), the policy (the team policy's ``__call__``, in whichever module its class is
    defined) and the rest; after a warm-up."""
    params = CableParams(n_robots=N_ROBOTS).with_episode(horizon_s)
    policy = load_policy(method, params)
    targets = sample_targets(params, episodes, seed=1)
    run_episodes(params.with_episode(2 * params.control_period), policy, targets)
    total, table = profiled(run_episodes, params, policy, targets)
    call = type(policy).__call__.__code__  # the team's call, wherever its class is defined
    split = {"physics kernels": 0.0, "observations": 0.0, "policy": 0.0}
    for key, (_, _, own, inclusive, _) in table.items():
        path, _, name = key
        if key == (call.co_filename, call.co_firstlineno, call.co_name):
            split["policy"] += inclusive
        elif path.endswith(os.path.join("physics", "kernels.py")) and name != "observe":
            split["physics kernels"] += own
        elif path.endswith(os.path.join("envs", "batch.py")) and name == "observe":
            split["observations"] += inclusive
    split["rest"] = total - sum(split.values())
    return {part: seconds / params.n_control_steps for part, seconds in split.items()}


def print_profile(quick: bool) -> None:
    episodes, horizon = SIZES["twin"][quick]
    for method in PROFILED:
        split = period_split(method, episodes, horizon)
        total = sum(split.values())
        parts = ", ".join(f"{part} {1e3 * t:.2f} ms ({100 * t / total:.0f}%)" for part, t in split.items())
        print(f"{method:9s} {1e3 * total:.2f} ms per period at {episodes} episodes: {parts}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter horizons and batches")
    parser.add_argument(
        "--warp-worlds",
        type=int,
        metavar="B",
        help="episodes (worlds) of the warp row (default 1024, --quick 64; a GPU wants more)",
    )
    parser.add_argument(
        "--profile",
        action="store_true",
        help="instead: where a control period's time goes (the twin, baseline and GFS)",
    )
    parser.add_argument("--rss-child", type=int, metavar="B", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.warp_worlds is not None and args.warp_worlds < 1:
        parser.error(f"--warp-worlds must be a positive integer, got {args.warp_worlds}")
    if args.rss_child:
        peak_rss_child(args.rss_child)
        return
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f}; mujoco {mujoco.__version__}; N = {N_ROBOTS}"
    )
    if args.profile:
        print_profile(args.quick)
        return
    device = warp_device()
    rows = measure(args.quick, device is not None, args.warp_worlds)
    for name, rate, episodes, horizon in rows:
        size = f"worlds x {horizon:g} s on {device}" if name == "warp" else f"episodes x {horizon:g} s"
        print(f"{name:20s} {rate:14,.0f} env-steps/s   ({episodes} {size})")
    if device is None:
        print("warp               not measured: MuJoCo Warp is not installed (pip install 'cable_mj[warp]')")
    else:
        print(f"warp set-up per run (model upload, graph capture; included above): {warp_setup_s(rows):.2f} s")
    rates = {name: rate for name, rate, _, _ in rows}
    print(f"mujoco all threads vs 1 thread: {rates['mujoco_all_threads'] / rates['mujoco_1_thread']:.2f}x")
    print(f"twin all threads vs 1 thread: {rates['twin'] / rates['twin_1_thread']:.2f}x")
    print(f"twin 1 thread vs mujoco 1 thread: {rates['twin_1_thread'] / rates['mujoco_1_thread']:.1f}x")
    if "warp" in rates:
        print(f"warp vs mujoco all threads: {rates['warp'] / rates['mujoco_all_threads']:.2f}x")
    hz, scalar_peak, simd_peak = machine_peak_flops()
    flops = twin_flops_per_step(N_ROBOTS)
    rate = rates["twin"] * flops
    print(
        f"twin (all threads): ~{flops} flop/env-step -> {rate / 1e9:.2f} GFLOP/s = {100 * rate / scalar_peak:.1f}% "
        f"of the scalar peak ({scalar_peak / 1e9:.0f} GFLOP/s), {100 * rate / simd_peak:.1f}% of the SIMD peak "
        f"({simd_peak / 1e9:.0f} GFLOP/s) at {hz / 1e9:.2f} GHz"
    )
    if not args.quick:
        before, peak = peak_rss(1000)
        print(
            f"peak RSS, 1000-episode x 20 s twin evaluation: {peak:.0f} MiB ({before:.0f} MiB before it, after imports)"
        )
    builds = ", ".join(f"{method} {seconds:.1f} s" for method, seconds in BUILD_S.items())
    print(f"compiled closed loop, numba's build on first use (not in the rows above): {builds}")
    closed = {"baseline": ("twin_compiled", "twin")} | {m: (f"twin_{m}_compiled", f"twin_{m}") for m in LEARNED}
    speedups = ", ".join(f"{m} {rates[c] / rates[p]:.2f}x" for m, (c, p) in closed.items())
    print(f"compiled vs Python closed loop: {speedups}")
    print(f"twin_vs_dm_control_loop: {rates['twin'] / rates['python_loop']:.1f}x")
    print(f"twin_vs_mujoco_rollout: {rates['twin'] / rates['mujoco_all_threads']:.1f}x")
    print(f"twin_compiled_vs_mujoco_rollout: {rates['twin_compiled'] / rates['mujoco_all_threads']:.1f}x")
    print(f"vector_env_vs_dm_control_loop: {rates['vector_env'] / rates['python_loop']:.1f}x")
    shares = ", ".join(f"{m} {rates[c] / rates['vector_env']:.2f}x" for m, (c, _) in closed.items())
    print(f"compiled_closed_loop_vs_vector_env: {shares}")


if __name__ == "__main__":
    main()
