"""Mamdani evaluations per second: cable_mj.methods.gfs.fuzzy (one batched call) vs skfuzzy.control.

Run: PYTHONPATH=src python benchmarks/bench_fuzzy.py [--batch 100000] [--skfuzzy 300]
Both evaluate the same 116-gene system (the knowledge seed with random rule consequents, so
every output set is used) on the same random inputs; ours also with per-row parameters.
"""

from __future__ import annotations

import argparse
import time

import networkx
import numpy as np
from skfuzzy import control as ctrl
from skfuzzy import trimf

from cable_mj.methods.gfs import fuzzy
from cable_mj.methods.gfs import ga as gfs
from cable_mj.physics.params import CableParams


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


def per_second(fn, count: int) -> float:
    start = time.perf_counter()
    fn()
    return count / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=100_000)
    ap.add_argument("--skfuzzy", type=int, default=300)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    params = CableParams()
    genes = gfs.knowledge_seed(params)
    genes[35:] = rng.integers(0, 5, fuzzy.N_RULES)
    x = rng.uniform(-1, 1, (args.batch, 4))
    x[:, 0] *= 0.1  # rho near the target, where several sets overlap
    fis = fuzzy.compile_fis(genes, params.hold_voltage)
    fuzzy.infer(x[:10], fis)  # JIT warm-up (cached on disk after the first run)
    ours = per_second(lambda: fuzzy.infer(x, fis), args.batch)
    rows = fuzzy.compile_fis(np.broadcast_to(genes, (args.batch, fuzzy.N_GENES)), params.hold_voltage)
    ours_rows = per_second(lambda: fuzzy.infer(x, rows), args.batch)

    sim, names = skfuzzy_simulation(genes)

    def run_skfuzzy():
        for xi in x[: args.skfuzzy]:
            for n, v in zip(names, xi):
                sim.input[n] = v
            sim.compute()

    theirs = per_second(run_skfuzzy, args.skfuzzy)
    print(f"cable_mj.methods.gfs.fuzzy, shared parameters : {ours:12.4g} evaluations/s ({args.batch} in one call)")
    print(f"cable_mj.methods.gfs.fuzzy, per-row parameters: {ours_rows:12.4g} evaluations/s")
    print(f"skfuzzy ControlSystemSimulation   : {theirs:12.4g} evaluations/s ({args.skfuzzy} evaluations)")
    print(f"ratio (shared / skfuzzy)          : {ours / theirs:12.4g}x")


if __name__ == "__main__":
    main()
