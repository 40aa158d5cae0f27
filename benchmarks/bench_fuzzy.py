"""Mamdani evaluations per second: cable_mj.methods.gfs.fuzzy (one batched call) vs skfuzzy.control.

Run: PYTHONPATH=src python benchmarks/bench_fuzzy.py [--batch 100000] [--skfuzzy 300]
Both evaluate the same 116-gene system (the knowledge seed with random rule consequents, so
every output set is used) on the same random inputs; ours also with per-row parameters, and the
shipped gfs5 team on the inputs its robots see in their closed loop (recorded from the twin),
in the calls the evaluator makes (one per control period for the whole team); and one call of
a few sizes on one thread and on all (``PARALLEL_MIN_EVALUATIONS``: an evaluation's 100 x 5
rows, a GA batch's 456 x 5).
"""

from __future__ import annotations

import argparse

import networkx
import numpy as np
from skfuzzy import control as ctrl
from skfuzzy import trimf

from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import scenario_set
from cable_mj.methods import load_policy
from cable_mj.methods.gfs import fuzzy
from cable_mj.methods.gfs import ga as gfs
from cable_mj.physics.params import CableParams

from timing import fastest  # benchmarks/timing.py, beside this script


def skfuzzy_simulation(genes):
    """The same FIS in skfuzzy (input universes 401 points, output on fuzzy.UNIVERSE)."""
    grid = np.linspace(-1, 1, 401)
    names = fuzzy.INPUT_NAMES["world"]
    ants = [ctrl.Antecedent(grid, n) for n in names]
    out = ctrl.Consequent(fuzzy.UNIVERSE, "v", defuzzify_method="centroid")
    for ant, sets in zip(ants, fuzzy.input_sets(genes)):
        for k, tri in enumerate(sets):
            ant[f"mf{k + 1}"] = trimf(grid, tri)
    for j, tri in enumerate(fuzzy.output_sets(genes)):
        out[f"out{j + 1}"] = trimf(fuzzy.UNIVERSE, tri)
    rules = []
    for a, c in zip(fuzzy.RULE_ANTECEDENTS, fuzzy.consequents(genes)):
        term = ants[0][f"mf{a[0] + 1}"] & ants[1][f"mf{a[1] + 1}"] & ants[2][f"mf{a[2] + 1}"] & ants[3][f"mf{a[3] + 1}"]
        rules.append(ctrl.Rule(term, out[f"out{c + 1}"]))
    system = ctrl.ControlSystem()
    system.graph = networkx.compose_all([r.graph for r in rules])  # ControlSystem(rules) without its O(n^2) scan
    return ctrl.ControlSystemSimulation(system, cache=False), names


def per_second(fn, count: int, repeats: int = 1) -> float:
    """Evaluations per second of the fastest of ``repeats`` calls of fn (``count`` evaluations each)."""
    return count / fastest(fn, repeats)


class Recorder:
    """A team policy that keeps every input batch it is handed (and acts as the one it wraps)."""

    def __init__(self, policy):
        self.policy, self.frame, self.calls = policy, policy.frame, []

    def __call__(self, inputs):
        self.calls.append(inputs.copy())
        return self.policy(inputs)


def closed_loop_calls(episodes: int) -> tuple:
    """The shipped gfs5 team and the inputs of every call the evaluator makes to it (one per
    control period, the whole team) in ``episodes`` twin episodes of 2 s on test targets."""
    params = CableParams(n_robots=5).with_episode(2.0)
    team = Recorder(load_policy("gfs", params))
    run_episodes(params, team, scenario_set(params, "test", episodes))
    return team.policy, team.calls


def call_rate(fis, x, threaded: bool) -> float:
    """Evaluations/s of one kernel call on the rows x (row r under system r of ``fis``), on
    one thread or on every thread, the fastest of 20."""
    n = len(x)
    args = (np.ascontiguousarray(x), np.arange(n), np.arange(n), *fuzzy._flat(fis), fis.universe, fis.no_fire)
    if threaded:
        return per_second(lambda: fuzzy._infer_parallel(*args, np.empty(n)), n, 20)
    return per_second(lambda: fuzzy._infer_rows(0, n, *args, np.empty(n)), n, 20)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=100_000)
    ap.add_argument("--skfuzzy", type=int, default=300)
    ap.add_argument("--closed-loop-episodes", type=int, default=4096, help="episodes side by side in the recorded loop")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    params = CableParams()
    genes = gfs.knowledge_seed(params)
    genes[35:] = rng.integers(0, 5, fuzzy.N_RULES)
    x = rng.uniform(-1, 1, (args.batch, 4))
    x[:, 0] *= 0.1  # rho near the target, where several sets overlap
    fis = fuzzy.compile_fis(genes, params.hold_voltage)
    fuzzy.infer(x[:10], fis)  # JIT warm-up (cached on disk after the first run)
    ours = per_second(lambda: fuzzy.infer(x, fis), args.batch, 3)
    rows = fuzzy.compile_fis(np.broadcast_to(genes, (args.batch, fuzzy.N_GENES)), params.hold_voltage)
    ours_rows = per_second(lambda: fuzzy.infer(x, rows), args.batch, 3)
    team, calls = closed_loop_calls(args.closed_loop_episodes)
    in_loop = per_second(lambda: [team(inputs) for inputs in calls], sum(i.shape[0] * i.shape[1] for i in calls), 3)
    sizes = [(n, call_rate(rows, x[:n], False), call_rate(rows, x[:n], True)) for n in (500, 1000, 2280, 5000)]

    sim, names = skfuzzy_simulation(genes)

    def run_skfuzzy():
        for xi in x[: args.skfuzzy]:
            for n, v in zip(names, xi):
                sim.input[n] = v
            sim.compute()

    theirs = per_second(run_skfuzzy, args.skfuzzy)
    print(f"cable_mj.methods.gfs.fuzzy, shared parameters : {ours:12.4g} evaluations/s ({args.batch} in one call)")
    print(f"cable_mj.methods.gfs.fuzzy, per-row parameters: {ours_rows:12.4g} evaluations/s")
    print(
        f"cable_mj.methods.gfs.fuzzy, gfs5 in its loop  : {in_loop:12.4g} evaluations/s "
        f"({args.closed_loop_episodes} episodes per call)"
    )
    for n, serial, threaded in sizes:
        print(f"one call of {n:5d} rows, 1 / all threads : {serial:12.4g} / {threaded:.4g} ({threaded / serial:.2f}x)")
    print(f"skfuzzy ControlSystemSimulation   : {theirs:12.4g} evaluations/s ({args.skfuzzy} evaluations)")
    print(f"ratio (shared / skfuzzy)          : {ours / theirs:12.4g}x")


if __name__ == "__main__":
    main()
