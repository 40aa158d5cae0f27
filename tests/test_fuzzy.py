"""The batched Mamdani FIS against scikit-fuzzy and the continuous centroid; genes and files."""

import functools
import operator

import numpy as np
import pytest

from cable_mj.errors import CableMJError
from cable_mj.methods.gfs import fuzzy
from cable_mj.physics.params import CableParams

skfuzzy = pytest.importorskip("skfuzzy")
from skfuzzy import control as ctrl  # noqa: E402

NO_FIRE = 1.5  # any value: these tests cover firing states only
INPUT_GRID = np.linspace(-1.0, 1.0, 401)  # skfuzzy's antecedent universe; input points lie on it


def random_system(rng) -> np.ndarray:
    """Canonical genes with input points on INPUT_GRID (skfuzzy interpolates input sets on it)
    and output sets whose edges are at least 1 V wide (a grid 0.12 V apart resolves their slopes).

    Input sets overlap, so some rule always fires: no-fire inputs are tested separately."""
    genes = np.zeros(fuzzy.N_GENES)
    for i in range(fuzzy.N_INPUTS):
        p1, p2, p3, p4, p5 = np.sort(rng.choice(INPUT_GRID[1:-1], 5, replace=False))
        genes[5 * i : 5 * i + 5] = [p2, p1, p3, p5, p4]  # sets overlap: some rule always fires
    for j in range(fuzzy.N_OUTPUT_SETS):
        a = rng.uniform(-12, 4)
        b = a + rng.uniform(1, 4)
        genes[20 + 3 * j : 23 + 3 * j] = [a, b, b + rng.uniform(1, 4)]
    genes[35:] = rng.integers(0, fuzzy.N_OUTPUT_SETS, fuzzy.N_RULES)
    return fuzzy.canonical(genes)


def memberships(genes, x):
    """Exact input memberships, (4 inputs, 3 sets)."""
    return np.array([[fuzzy._tri(v, *tri) for tri in sets] for v, sets in zip(x, fuzzy.input_sets(genes))])


def skfuzzy_system(genes, x):
    """The same FIS at input x, built with skfuzzy.control (min AND, max aggregation, centroid).

    skfuzzy needs ~0.3 s per system with all 81 rules, so only the rules that fire at x are
    built, those sharing a consequent OR-ed into one rule. Under max aggregation that is the
    same output: a rule firing at 0 clips its set to 0 (and ours still evaluates all 81)."""
    firing = memberships(genes, x)[np.arange(4), fuzzy.RULE_ANTECEDENTS].min(axis=1) > 0
    names = fuzzy.INPUT_NAMES["world"]
    ants = [ctrl.Antecedent(INPUT_GRID, n) for n in names]
    out = ctrl.Consequent(fuzzy.UNIVERSE, "v", defuzzify_method="centroid")
    for ant, sets in zip(ants, fuzzy.input_sets(genes)):
        for k, tri in enumerate(sets):
            ant[f"mf{k + 1}"] = skfuzzy.trimf(INPUT_GRID, tri)
    for j, tri in enumerate(fuzzy.output_sets(genes)):
        out[f"out{j + 1}"] = skfuzzy.trimf(fuzzy.UNIVERSE, tri)
    rules = []
    for j in np.unique(fuzzy.consequents(genes)[firing]):
        combos = fuzzy.RULE_ANTECEDENTS[firing & (fuzzy.consequents(genes) == j)]
        terms = [functools.reduce(operator.and_, [ant[f"mf{k + 1}"] for ant, k in zip(ants, a)]) for a in combos]
        rules.append(ctrl.Rule(functools.reduce(operator.or_, terms), out[f"out{j + 1}"]))
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False), names


def continuous_centroid(genes, x, fine=100_001):
    """Exact-triangle Mamdani output on a 0.24 mV grid (trapezoid error ~1e-7 V)."""
    u = np.linspace(-12, 12, fine)
    mu = memberships(genes, x)
    firing = mu[np.arange(4), fuzzy.RULE_ANTECEDENTS].min(axis=1)
    alpha = np.zeros(5)
    np.maximum.at(alpha, fuzzy.consequents(genes), firing)
    tri = fuzzy.output_sets(genes)
    shape = np.maximum(
        np.minimum((u - tri[:, :1]) / (tri[:, 1:2] - tri[:, :1]), (tri[:, 2:] - u) / (tri[:, 2:] - tri[:, 1:2])), 0
    )
    agg = np.minimum(alpha[:, None], shape).max(axis=0)
    return np.trapezoid(agg * u, u) / np.trapezoid(agg, u)


def test_matches_skfuzzy_and_converges_to_continuous_centroid():
    rng = np.random.default_rng(0)
    systems = [random_system(rng) for _ in range(200)]
    x = rng.uniform(-1, 1, (200, 4))
    x[:, 0] = rng.uniform(-0.3, 0.3, 200)  # many inputs where sets overlap
    ours = fuzzy.evaluate(x, np.stack(systems), NO_FIRE)
    on_fine_grid = fuzzy.infer(x, fuzzy.compile_fis(np.stack(systems), NO_FIRE, np.linspace(-12, 12, 2001)))
    for genes, xi, yi, fine in zip(systems, x, ours, on_fine_grid):
        sim, names = skfuzzy_system(genes, xi)
        for n, v in zip(names, xi):
            sim.input[n] = v
        sim.compute()
        assert abs(sim.output["v"] - yi) <= 1e-6
        exact = continuous_centroid(genes, xi)
        assert abs(exact - yi) <= 0.05  # U = 201: see the fuzzy module docstring
        assert abs(exact - fine) <= 1e-3


def test_broadcasting_per_row_parameters():
    rng = np.random.default_rng(1)
    genes = np.stack([random_system(rng) for _ in range(3)])
    x = rng.uniform(-1, 1, (5, 3, 4))
    batch = fuzzy.evaluate(x, genes, NO_FIRE)  # (5, 3): genes broadcast over the first axis
    single = np.array([[fuzzy.evaluate(x[i, j], genes[j], NO_FIRE) for j in range(3)] for i in range(5)])
    assert batch.shape == (5, 3)
    np.testing.assert_array_equal(batch, single)


def test_no_rule_fires_holds_the_cable():
    genes = random_system(np.random.default_rng(2))
    genes[0:5] = [-0.5, 0.0, 0.1, 0.2, 0.8]  # rho in (-0.5, 0) and (0.2, 0.8) is in no set
    params = CableParams(n_robots=3)
    policy = fuzzy.team_policy(np.stack([genes] * 3), params)
    x = np.tile([-0.2, 0.0, 0.0, 0.0], (2, 3, 1))
    np.testing.assert_array_equal(policy(x), params.hold_voltage)


def test_canonical_sorts_and_renumbers():
    rng = np.random.default_rng(3)
    genes = random_system(rng)
    shuffled = genes.copy()
    perm = rng.permutation(5)  # new set k is old set perm[k]
    shuffled[20:35] = fuzzy.output_sets(genes)[perm][:, ::-1].ravel()  # vertices reversed too
    shuffled[35:] = np.argsort(perm)[genes[35:].astype(int)]
    np.testing.assert_array_equal(fuzzy.canonical(shuffled), genes)
    x = rng.uniform(-1, 1, (50, 4))
    np.testing.assert_array_equal(fuzzy.evaluate(x, shuffled, NO_FIRE), fuzzy.evaluate(x, genes, NO_FIRE))


@pytest.mark.parametrize("bad", [2.5, -1, 5, np.nan])
def test_rule_genes_must_be_integers_in_range(bad):
    genes = random_system(np.random.default_rng(4))
    genes[40] = bad
    with pytest.raises(CableMJError, match="rule consequents integers"):
        fuzzy.canonical(genes)


def test_dict_round_trip_and_readable_rules():
    genes = random_system(np.random.default_rng(5))
    doc = fuzzy.fis_to_dict(genes)
    assert doc["rules"][0].startswith("rho=mf1 & phi=mf1 & vx=mf1 & vy=mf1 -> out")
    assert doc["inputs"]["rho"]["mf1"][:2] == [-1.0, -1.0]
    np.testing.assert_array_equal(fuzzy.fis_from_dict(doc), genes)
    doc["rules"][3] = "rho=mf1 -> out2"
    with pytest.raises(CableMJError, match="rule 4"):
        fuzzy.fis_from_dict(doc)


def test_controller_rows_must_match():
    genes = np.stack([random_system(np.random.default_rng(6))] * 2)
    with pytest.raises(CableMJError, match="2 systems"):
        fuzzy.FuzzyController(genes, NO_FIRE).act(np.zeros((3, 4)))


@pytest.mark.parametrize("shared", [False, True])
@pytest.mark.parametrize("batch", [7, 300])  # 300 episodes x 5 robots: the threaded kernel
@pytest.mark.parametrize("per_row", [False, True])  # a file's team, or a GA population's
def test_one_call_for_the_team_is_each_robot_on_its_own_row(shared, batch, per_row):
    rng = np.random.default_rng(9)
    params, n_systems = CableParams(n_robots=5), 1 if shared else 5
    pool = np.stack([random_system(rng) for _ in range(12)])
    genes = pool[rng.integers(0, len(pool), (batch, n_systems) if per_row else n_systems)]
    team = fuzzy.team_policy(genes, params, "robot" if shared else "world")
    x = rng.uniform(-1, 1, (batch, 5, 4))
    each_robot = np.stack([c.act(np.ascontiguousarray(x[:, i])) for i, c in enumerate(team.controllers)], axis=1)
    np.testing.assert_array_equal(team(x), each_robot)
    others = x.copy()
    others[:, 1:] = rng.permutation(others[:, 1:], axis=1) + rng.uniform(-0.1, 0.1, others[:, 1:].shape)
    np.testing.assert_array_equal(team(others)[:, 0], team(x)[:, 0])  # robot 0 reads its own row only
    if per_row:
        with pytest.raises(CableMJError, match=f"holds {batch} systems but got {batch + 1} input rows"):
            team(np.zeros((batch + 1, 5, 4)))


def full_sweep(genes, x, fis) -> float:
    """One evaluation the plain way, with the kernel's floating-point operations: all 81 rules,
    then every firing set at every grid interval of the sweep."""
    mu = memberships(genes, x)
    alpha = np.zeros(fuzzy.N_OUTPUT_SETS)
    for antecedent, j in zip(fuzzy.RULE_ANTECEDENTS, fis.consequent):
        alpha[j] = max(alpha[j], min(mu[np.arange(fuzzy.N_INPUTS), antecedent]))
    active = [j for j in range(fuzzy.N_OUTPUT_SETS) if alpha[j] > 0 and fis.support[j, 0] <= fis.support[j, 1]]
    if not active:
        return fis.no_fire
    s, u = fis.sampled, fis.universe
    area = moment = 0.0
    first, last = min(fis.support[active, 0]), max(fis.support[active, 1])
    g_prev = max([0.0] + [min(alpha[j], s[first, j]) for j in active])
    for k in range(first, last + 1):
        x0, dx = u[k], u[k + 1] - u[k]
        crossing = [j for j in active if (s[k, j] >= alpha[j]) != (s[k + 1, j] >= alpha[j])]
        cuts = sorted((alpha[j] - s[k, j]) / (s[k + 1, j] - s[k, j]) for j in crossing)
        levels = [max([0.0] + [min(alpha[j], s[k, j] + t * (s[k + 1, j] - s[k, j])) for j in active]) for t in cuts]
        g_end = max([0.0] + [min(alpha[j], s[k + 1, j]) for j in active])
        t_prev = 0.0
        for t, g in zip(cuts + [1.0], levels + [g_end]):
            w, x_left = (t - t_prev) * dx, x0 + t_prev * dx
            area += 0.5 * w * (g_prev + g)
            moment += w * (x_left * 0.5 * (g_prev + g) + w * (g_prev + 2.0 * g) / 6.0)
            t_prev, g_prev = t, g
    return moment / area if area > 0.0 else fis.no_fire


def wild_system(rng) -> np.ndarray:
    """Canonical genes anywhere in range: gaps between input sets (no rule fires), vertical
    edges, output vertices on the grid or between its points, sets that overlap or not."""
    genes = np.r_[rng.uniform(-1, 1, 20), rng.uniform(-12, 12, 15), rng.integers(0, fuzzy.N_OUTPUT_SETS, fuzzy.N_RULES)]
    if rng.random() < 0.3:
        genes[20:35] = np.round(genes[20:35] / 0.12) * 0.12
    if rng.random() < 0.2:
        genes[:20] = np.round(genes[:20] * 4) / 4
    return fuzzy.canonical(genes)


def test_kernel_gives_the_bits_of_a_full_sweep_at_any_batch_size():
    """The kernel skips rules and sets that cannot contribute; that must not move a bit, nor
    may the batch's size (serial or parallel kernel, chunking) or a row's neighbours."""
    rng = np.random.default_rng(4)
    genes = np.stack([wild_system(rng) for _ in range(300)])
    x = rng.uniform(-1, 1, (300, 4))
    x[:, 0] *= rng.uniform(0, 1, 300)
    x[:60] = np.round(x[:60] * 4) / 4  # on set vertices
    fis = fuzzy.compile_fis(genes, NO_FIRE)
    batch = fuzzy.infer(x, fis)
    plain = [full_sweep(g, xi, fuzzy.compile_fis(g, NO_FIRE)) for g, xi in zip(genes, x)]
    np.testing.assert_array_equal(batch, plain)
    assert 0 < np.count_nonzero(batch == NO_FIRE) < 150  # both kinds of input occur
    big = np.tile(x, (fuzzy.PARALLEL_MIN_EVALUATIONS // 300 + 1, 1))
    on_threads = fuzzy.infer(big, fuzzy.compile_fis(np.tile(genes, (len(big) // 300, 1)), NO_FIRE))
    np.testing.assert_array_equal(on_threads, np.tile(batch, len(big) // 300))
