"""Batched Mamdani fuzzy inference for the genetic fuzzy controllers.

One FIS maps a robot's four scaled inputs (rho, phi, v1, v2), each in [-1, 1], to a voltage.
It is fully described by 116 genes:

- genes[0:20]: 5 points per input. mf1 = (-1, -1, p1), mf2 = (p2, p3, p4), mf3 = (p5, 1, 1).
- genes[20:35]: 5 output triangles (a, b, c) on [-12, 12] V.
- genes[35:116]: the consequent (0..4) of each of the 3^4 = 81 rules, rule r = (i0, i1, i2, i3)
  with r = 27 i0 + 9 i1 + 3 i2 + i3 meaning "rho is mf(i0+1) & phi is mf(i1+1) & ...".

A team file holds one FIS per robot (kind ``gfs``, world-frame velocities, the paper) or one
FIS for every robot (kind ``gfs-shared``, robot-frame velocities, *Frontiers*: the inputs are
then the same for every robot in the same relative situation, so one rule base serves a team
of any size).

Inference: min for AND, max aggregation of the min-clipped output sets, centroid
defuzzification. Because clipping is a min and aggregation a max, only the 5 clip levels
alpha_j = max over rules with consequent j of the rule's firing strength matter, so the output
side costs at most 5 x U per evaluation, not 81 x U; the kernel visits only the rules whose
inputs all lie in their sets (~16 of 81) and, along the output grid, only the sets that fire
and are nonzero there, which gives the same sums in the same order, so the same bits.

Discretisation (chosen to equal scikit-fuzzy's ``skfuzzy.control`` on the same universe):

- Output sets are sampled on a uniform universe of ``UNIVERSE_SIZE`` = 201 points over
  [-12, 12] V (0.12 V apart) and linearly interpolated between samples, as skfuzzy does. In
  each grid interval the points where a sampled set crosses its clip level are inserted (as
  skfuzzy's ``_interp_universe_fast`` does) and the centroid of the resulting piecewise-linear
  curve is computed exactly, trapezoid by trapezoid (skfuzzy's ``defuzz.centroid``). What
  this discretisation misses against the continuous triangles is a set's peak between two
  samples and the crossing of two different sets' edges inside one interval, an error of
  order (grid step)^2 x edge slope per kink. For random sets with edges >= 1 V wide the
  centroid is within 1e-3 V of the continuous one for a median system at U = 201 (worst of
  200: 0.03 V), and for every system at U = 2001 (tests/test_fuzzy.py). 201 points is the
  speed/accuracy choice for training: 0.03 V is 0.1 % of the voltage range.
- Input memberships are the exact triangles. skfuzzy instead interpolates each antecedent's
  set sampled on its own universe, which is exact only when the set's vertices lie on that
  grid; the cross-check therefore picks input points on skfuzzy's input grid.
- When no rule fires (possible where a gap is left between input sets) the output is the
  ``no_fire_volts`` the system is compiled with: the team's hold voltage
  (``CableParams.hold_voltage``), so a motor with no opinion holds its cable at the home
  tension. (0 V instead lets a tensioned cable out: the GA learned to use the gaps as a sixth,
  untunable "slowly let out" action -- two robots of the first shipped gfs3 had no rule firing
  in ~70 % of control steps -- and a team that drifted out of its rules unreeled.) skfuzzy
  raises ``EmptyMembershipError`` there, so the cross-check covers firing states only.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numba
import numpy as np

from cable_mj.envs.policy import DecentralisedPolicy
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import load_controller, systems
from cable_mj.io.outputs import show
from cable_mj.physics.params import CableParams

N_INPUTS, N_INPUT_SETS, N_OUTPUT_SETS = 4, 3, 5
N_RULES = N_INPUT_SETS**N_INPUTS
#: The gene layout, defined here only: 5 points per input, 3 vertices per output set, 1 gene per rule.
POINTS_PER_INPUT, VERTICES_PER_SET = 5, 3
N_REAL_GENES = N_INPUTS * POINTS_PER_INPUT + N_OUTPUT_SETS * VERTICES_PER_SET
INPUT_POINTS = slice(0, N_INPUTS * POINTS_PER_INPUT)
OUTPUT_POINTS = slice(INPUT_POINTS.stop, N_REAL_GENES)
RULE_GENES = slice(N_REAL_GENES, N_REAL_GENES + N_RULES)
N_GENES = N_REAL_GENES + N_RULES
OUTPUT_RANGE = 12.0
#: Lower/upper bound of each real gene (input points on [-1, 1], output vertices on +-12 V).
REAL_LOW = np.r_[np.full(INPUT_POINTS.stop, -1.0), np.full(N_REAL_GENES - INPUT_POINTS.stop, -OUTPUT_RANGE)]
REAL_HIGH = -REAL_LOW
#: Block of each gene, the unit crossover copies whole: an input's points, an output set's
#: vertices, one rule.
GENE_BLOCKS = np.r_[
    np.repeat(np.arange(N_INPUTS), POINTS_PER_INPUT),
    N_INPUTS + np.repeat(np.arange(N_OUTPUT_SETS), VERTICES_PER_SET),
    N_INPUTS + N_OUTPUT_SETS + np.arange(N_RULES),
]
UNIVERSE_SIZE = 201
UNIVERSE = np.linspace(-OUTPUT_RANGE, OUTPUT_RANGE, UNIVERSE_SIZE)
INPUT_NAMES = {"world": ("rho", "phi", "vx", "vy"), "robot": ("rho", "phi", "vr", "vt")}
#: Antecedent set index of each input for each rule, shape (81, 4); rho varies slowest.
RULE_ANTECEDENTS = np.array(list(itertools.product(range(N_INPUT_SETS), repeat=N_INPUTS)))


# -- genome <-> sets ------------------------------------------------------------------------------


def canonical(genes: np.ndarray) -> np.ndarray:
    """Genes in canonical form: points clipped to their ranges, p2 <= p3 <= p4, each output
    triangle's vertices sorted, the output sets ordered by peak (rules renumbered to match).

    Canonical genes decode one-to-one, and set k means the same kind of action in every
    individual, which keeps crossover meaningful."""
    genes = np.array(genes, dtype=np.float64)
    if genes.shape[-1] != N_GENES:
        raise CableMJError(f"a fuzzy system has {N_GENES} genes, got {genes.shape[-1]}")
    rules = genes[..., RULE_GENES]
    if (
        not np.all(np.isfinite(genes))
        or np.any(rules != np.round(rules))
        or np.any(rules < 0)
        or np.any(rules >= N_OUTPUT_SETS)
    ):  # np.any: an empty batch (no random teams) is valid
        raise CableMJError(f"fuzzy genes must be finite and rule consequents integers 0..{N_OUTPUT_SETS - 1}")
    pts = np.clip(genes[..., INPUT_POINTS].reshape(genes.shape[:-1] + (N_INPUTS, POINTS_PER_INPUT)), -1.0, 1.0)
    pts[..., 1:4] = np.sort(pts[..., 1:4], axis=-1)
    out = np.sort(
        np.clip(genes[..., OUTPUT_POINTS], -OUTPUT_RANGE, OUTPUT_RANGE).reshape(
            genes.shape[:-1] + (N_OUTPUT_SETS, VERTICES_PER_SET)
        ),
        axis=-1,
    )
    order = np.argsort(out[..., 1], axis=-1, kind="stable")
    out = np.take_along_axis(out, order[..., None], axis=-2)
    rank = np.argsort(order, axis=-1)  # new index of each old set
    rules = np.take_along_axis(rank, rules.astype(np.int64), axis=-1)
    genes[..., INPUT_POINTS] = pts.reshape(genes.shape[:-1] + (INPUT_POINTS.stop,))
    genes[..., OUTPUT_POINTS] = out.reshape(genes.shape[:-1] + (N_REAL_GENES - INPUT_POINTS.stop,))
    genes[..., RULE_GENES] = rules
    return genes


def input_sets(genes: np.ndarray) -> np.ndarray:
    """Input triangles (a, b, c), shape (..., 4 inputs, 3 sets, 3)."""
    p = np.asarray(genes)[..., INPUT_POINTS].reshape(np.shape(genes)[:-1] + (N_INPUTS, POINTS_PER_INPUT))
    lo, hi = np.full(p.shape[:-1], -1.0), np.full(p.shape[:-1], 1.0)
    return np.stack([np.stack([lo, lo, p[..., 0]], -1), p[..., 1:4], np.stack([p[..., 4], hi, hi], -1)], -2)


def output_sets(genes: np.ndarray) -> np.ndarray:
    """Output triangles (a, b, c) in volts, shape (..., 5, 3)."""
    return np.asarray(genes)[..., OUTPUT_POINTS].reshape(np.shape(genes)[:-1] + (N_OUTPUT_SETS, VERTICES_PER_SET))


def consequents(genes: np.ndarray) -> np.ndarray:
    """Output set index of each rule, shape (..., 81), int64."""
    return np.asarray(genes)[..., RULE_GENES].astype(np.int64)


# -- inference kernel -----------------------------------------------------------------------------


class CompiledFIS(NamedTuple):
    """What the kernel reads, precomputed once per parameter set (a controller's lifetime)."""

    points: np.ndarray  # (..., 4, 5) input points
    sampled: np.ndarray  # (..., U, 5) output set memberships on UNIVERSE
    support: np.ndarray  # (..., 5, 2) first/last grid interval where each set is nonzero
    consequent: np.ndarray  # (..., 81) int64
    universe: np.ndarray  # (U,) output universe
    no_fire: float  # output where no rule fires


def sample_triangles(tri: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Triangles (..., 3) sampled at x (U,) -> (..., U), with skfuzzy ``trimf``'s conventions
    (membership 1 exactly at the peak, vertical edges allowed)."""
    a, b, c = (tri[..., k, None] for k in range(3))
    with np.errstate(divide="ignore", invalid="ignore"):
        rise = np.where((a < x) & (x < b), (x - a) / (b - a), 0.0)
        fall = np.where((b < x) & (x < c), (c - x) / (c - b), 0.0)
    return np.where(x == b, 1.0, rise + fall)


def compile_fis(genes: np.ndarray, no_fire_volts: float, universe: np.ndarray = UNIVERSE) -> CompiledFIS:
    """Decode genes (..., 116) into the kernel's arrays, on a uniform output ``universe``;
    ``no_fire_volts`` is the output where no rule fires (the hold voltage, see the module doc)."""
    genes = canonical(genes)
    size = len(universe)
    sampled = sample_triangles(output_sets(genes), universe)
    nonzero = sampled > 0
    first = np.where(nonzero.any(-1), np.argmax(nonzero, axis=-1) - 1, size)
    last = np.where(nonzero.any(-1), size - 1 - np.argmax(nonzero[..., ::-1], axis=-1), -1)
    support = np.stack([np.maximum(first, 0), np.minimum(last, size - 2)], -1).astype(np.int64)
    points = np.ascontiguousarray(genes[..., INPUT_POINTS].reshape(genes.shape[:-1] + (N_INPUTS, POINTS_PER_INPUT)))
    return CompiledFIS(
        points,
        np.ascontiguousarray(np.swapaxes(sampled, -1, -2)),
        support,
        np.ascontiguousarray(consequents(genes)),  # a column slice of the genes: copied once here
        np.ascontiguousarray(universe, dtype=np.float64),
        float(no_fire_volts),
    )


@numba.njit(error_model="numpy", cache=True, inline="always")
def _tri(x, a, b, c):
    """skfuzzy ``trimf`` at one point."""
    if x == b:
        return 1.0
    if a < x < b:
        return (x - a) / (b - a)
    if b < x < c:
        return (c - x) / (c - b)
    return 0.0


@numba.njit(error_model="numpy", cache=True, inline="always")
def _aggregate(alpha, sets, n_sets, sampled, k, t):
    """max over ``sets[:n_sets]`` of min(alpha_j, set j interpolated at fraction t of grid interval k)."""
    g = 0.0
    for q in range(n_sets):
        j = sets[q]
        g = max(g, min(alpha[j], sampled[k, j] + t * (sampled[k + 1, j] - sampled[k, j])))
    return g


@numba.njit(error_model="numpy", cache=True, inline="always")
def _trapezoid(x0, w, g1, g2):
    """(area, first moment) under the segment from (x0, g1) to (x0 + w, g2)."""
    return 0.5 * w * (g1 + g2), w * (x0 * 0.5 * (g1 + g2) + w * (g1 + 2.0 * g2) / 6.0)


@numba.njit(error_model="numpy", cache=True, inline="always")
def _insert(values, n, v):
    """Insert v into the sorted ``values[:n]`` (n is at most a handful: insertion sort)."""
    c = n
    while c > 0 and values[c - 1] > v:
        values[c] = values[c - 1]
        c -= 1
    values[c] = v


@numba.njit(error_model="numpy", cache=True, inline="always")
def _clip_levels(x, points, consequent, mu, alpha):
    """alpha_j: the largest firing strength (min over the 4 memberships) of the rules with
    consequent j. A rule with a zero membership cannot raise an alpha, so each loop level skips
    the sets its input is outside of: ~16 of the 81 rules are visited."""
    for i in range(N_INPUTS):
        p = points[i]
        mu[i, 0] = _tri(x[i], -1.0, -1.0, p[0])
        mu[i, 1] = _tri(x[i], p[1], p[2], p[3])
        mu[i, 2] = _tri(x[i], p[4], 1.0, 1.0)
    alpha[:] = 0.0
    for i0 in range(N_INPUT_SETS):
        if mu[0, i0] == 0.0:
            continue
        for i1 in range(N_INPUT_SETS):
            w01 = min(mu[0, i0], mu[1, i1])
            if w01 == 0.0:
                continue
            for i2 in range(N_INPUT_SETS):
                if mu[2, i2] == 0.0:
                    continue
                r = N_INPUT_SETS * (N_INPUT_SETS * (N_INPUT_SETS * i0 + i1) + i2)
                for i3 in range(N_INPUT_SETS):
                    w = min(w01, min(mu[2, i2], mu[3, i3]))
                    j = consequent[r + i3]
                    if w > alpha[j]:
                        alpha[j] = w


@numba.njit(error_model="numpy", cache=True, inline="always")
def _centroid(alpha, sampled, support, universe, no_fire, active, bounds, cover, cuts):
    """Centroid of the aggregated output (max of the sets clipped at ``alpha``), swept interval
    by interval over the grid; ``no_fire`` where nothing fires.

    The sweep is cut into pieces where an active set's support starts or ends, and each piece
    visits only the sets nonzero in it: a set outside its support adds nothing to the max and
    no kink, so the sums are the ones over every active set, to the bit (the grid intervals and
    kinks are summed in the same order as a sweep of every set would)."""
    n_active, n_bounds = 0, 0
    for j in range(alpha.shape[0]):
        if alpha[j] > 0.0 and support[j, 0] <= support[j, 1]:
            active[n_active] = j
            n_active += 1
            _insert(bounds, n_bounds, support[j, 0])
            _insert(bounds, n_bounds + 1, support[j, 1] + 1)
            n_bounds += 2
    if n_active == 0:
        return no_fire
    area = moment = 0.0
    g_prev = _aggregate(alpha, active, n_active, sampled, bounds[0], 0.0)
    for piece in range(n_bounds - 1):
        k_first, k_end = bounds[piece], bounds[piece + 1]
        n_cover = 0
        for q in range(n_active):
            j = active[q]
            if support[j, 0] <= k_first and k_end - 1 <= support[j, 1]:
                cover[n_cover] = j
                n_cover += 1
        if n_cover == 1:  # one set alone, the common case: the same sums without the loops over sets and kinks
            j = cover[0]
            a = alpha[j]
            for k in range(k_first, k_end):
                x0, dx = universe[k], universe[k + 1] - universe[k]
                m1, m2 = sampled[k, j], sampled[k + 1, j]
                g_end = min(a, m2)
                if (m1 >= a) != (m2 >= a):
                    t = (a - m1) / (m2 - m1)
                    g = _aggregate(alpha, cover, 1, sampled, k, t)
                    da, dm = _trapezoid(x0, t * dx, g_prev, g)
                    area, moment, g_prev, x0, dx = area + da, moment + dm, g, x0 + t * dx, (1.0 - t) * dx
                da, dm = _trapezoid(x0, dx, g_prev, g_end)
                area, moment, g_prev = area + da, moment + dm, g_end
            continue
        for k in range(k_first, k_end):
            x0, dx = universe[k], universe[k + 1] - universe[k]
            n_cuts, g_end = 0, 0.0
            for q in range(n_cover):
                j = cover[q]
                a, m1, m2 = alpha[j], sampled[k, j], sampled[k + 1, j]
                g_end = max(g_end, min(a, m2))
                if (m1 >= a) != (m2 >= a):  # set j crosses its clip level here: a kink (skfuzzy inserts it)
                    _insert(cuts, n_cuts, (a - m1) / (m2 - m1))
                    n_cuts += 1
            t_prev = 0.0
            for c in range(n_cuts):
                g = _aggregate(alpha, cover, n_cover, sampled, k, cuts[c])
                da, dm = _trapezoid(x0 + t_prev * dx, (cuts[c] - t_prev) * dx, g_prev, g)
                area, moment, t_prev, g_prev = area + da, moment + dm, cuts[c], g
            da, dm = _trapezoid(x0 + t_prev * dx, (1.0 - t_prev) * dx, g_prev, g_end)
            area, moment, g_prev = area + da, moment + dm, g_end
    return moment / area if area > 0.0 else no_fire


#: Rows per task of the parallel kernel: a few microseconds of work each, so a thread's share
#: is many tasks and the scratch arrays are allocated once per task, not per evaluation.
CHUNK = 64


@numba.njit(error_model="numpy", cache=True)
def _infer_rows(first, end, inputs, input_row, param_row, points, sampled, support, consequent, universe, no_fire, out):
    """Mamdani evaluations of rows ``first..end-1`` of a flattened batch into ``out``: row r
    reads inputs[input_row[r]] under parameter set param_row[r]."""
    n_sets = sampled.shape[-1]
    mu, alpha, cuts = np.empty((N_INPUTS, N_INPUT_SETS)), np.empty(n_sets), np.empty(n_sets)
    active, bounds, cover = np.empty(n_sets, np.int64), np.empty(2 * n_sets, np.int64), np.empty(n_sets, np.int64)
    for r in range(first, end):
        p = param_row[r]
        _clip_levels(inputs[input_row[r]], points[p], consequent[p], mu, alpha)
        out[r] = _centroid(alpha, sampled[p], support[p], universe, no_fire, active, bounds, cover, cuts)


@numba.njit(error_model="numpy", cache=True, parallel=True)
def _infer_parallel(inputs, input_row, param_row, points, sampled, support, consequent, universe, no_fire, out):
    """:func:`_infer_rows` over every row, in chunks spread over numba's threads."""
    n = out.shape[0]
    for chunk in numba.prange((n + CHUNK - 1) // CHUNK):
        rows = chunk * CHUNK, min(n, (chunk + 1) * CHUNK)
        _infer_rows(*rows, inputs, input_row, param_row, points, sampled, support, consequent, universe, no_fire, out)


#: Evaluations per call from which the parallel kernel is used. A team's call is one row per
#: robot and episode. On idle cores a second thread pays from a few hundred rows
#: (``benchmarks/bench_fuzzy.py``: 2.0x at 500), but on a busy machine each call waits for a
#: descheduled thread, so an evaluation's 100 episodes x 5 robots stay on one thread, as its
#: physics does (``cable_mj.physics.twin.PARALLEL_MIN_BATCH``), and a GA batch's 456 x 5 use
#: every thread it is given (``--threads``).
PARALLEL_MIN_EVALUATIONS = 1024


def _rows_of(batch: tuple, shape: tuple) -> np.ndarray:
    """Index into a flattened ``batch`` of each row of the broadcast ``shape``."""
    rows = np.arange(math.prod(batch))
    return rows if batch == shape else np.broadcast_to(rows.reshape(batch), shape).ravel()


def _flat(fis: CompiledFIS) -> tuple:
    """The kernel's per-system arrays of ``fis``, its batch dims flattened into one (views:
    compile_fis made them contiguous, so the kernel is compiled, and cached, for one layout)."""
    n = math.prod(fis.points.shape[:-2])
    return (
        fis.points.reshape(n, N_INPUTS, POINTS_PER_INPUT),
        fis.sampled.reshape((n,) + fis.sampled.shape[-2:]),
        fis.support.reshape(n, -1, 2),
        fis.consequent.reshape(n, N_RULES),
    )


def _evaluate_rows(inputs, input_row, param_row, systems: tuple, fis: CompiledFIS) -> np.ndarray:
    """(R,) outputs: row r is ``inputs[input_row[r]]`` (inputs (M, 4), contiguous) under system
    ``param_row[r]`` of the flattened ``systems``, on ``fis``'s universe and no-fire output."""
    out = np.empty(len(input_row))
    args = (inputs, input_row, param_row, *systems, fis.universe, fis.no_fire, out)
    if len(out) >= PARALLEL_MIN_EVALUATIONS:
        _infer_parallel(*args)
    else:
        _infer_rows(0, len(out), *args)
    return out


def infer(inputs: np.ndarray, fis: CompiledFIS) -> np.ndarray:
    """Crisp outputs for inputs (..., 4) under compiled systems, broadcasting batch dims."""
    inputs = np.asarray(inputs, dtype=np.float64)
    if inputs.shape[-1:] != (N_INPUTS,):
        raise CableMJError(f"a fuzzy system reads {N_INPUTS} inputs per row, got shape {inputs.shape}")
    input_batch, param_batch = inputs.shape[:-1], fis.points.shape[:-2]
    shape = np.broadcast_shapes(input_batch, param_batch)
    rows = _rows_of(input_batch, shape), _rows_of(param_batch, shape)
    return _evaluate_rows(np.ascontiguousarray(inputs.reshape(-1, N_INPUTS)), *rows, _flat(fis), fis).reshape(shape)


def evaluate(inputs: np.ndarray, genes: np.ndarray, no_fire_volts: float) -> np.ndarray:
    """Mamdani outputs (...,) for inputs (..., 4) and genes (..., 116), broadcasting."""
    return infer(inputs, compile_fis(genes, no_fire_volts))


class FuzzyController:
    """A robot's GFS as a :class:`~cable_mj.envs.policy.RobotController`: genes (116,) for one
    system, or (B, 116) for one system per batch row (a GA population)."""

    def __init__(self, genes: np.ndarray, no_fire_volts: float):
        self.genes = canonical(genes)
        if self.genes.ndim not in (1, 2):
            raise CableMJError(f"FuzzyController genes must have shape (116,) or (B, 116), got {self.genes.shape}")
        self.fis = compile_fis(self.genes, no_fire_volts)

    def act(self, inputs: np.ndarray) -> np.ndarray:
        if self.genes.ndim == 2 and len(inputs) != len(self.genes):
            raise CableMJError(f"controller holds {len(self.genes)} systems but got {len(inputs)} input rows")
        return infer(inputs, self.fis)


class FuzzyTeamPolicy(DecentralisedPolicy):
    """A GFS team in one kernel call per control period, not one per robot: row (b, i) is robot
    i's system on robot i's own inputs, and the kernel computes every row on its own, so this is
    the decentralised policy of its controllers to the bit, with N times the rows per call
    (enough for the threads in a GA population's batch). Its controllers come from
    :func:`team_policy`: one universe, one no-fire voltage."""

    def __init__(self, controllers: list[FuzzyController], frame: str, name: str):
        super().__init__(controllers, frame, name)
        distinct = list({id(c): c for c in controllers}.values())
        flat = [_flat(c.fis) for c in distinct]
        self._systems = tuple(np.concatenate(arrays) for arrays in zip(*flat))
        first = dict(zip(map(id, distinct), np.cumsum([0] + [len(f[0]) for f in flat])))
        self._first = np.array([first[id(c)] for c in controllers])  # robot i's first system
        self._rows = np.array([len(c.genes) if c.genes.ndim == 2 else 0 for c in controllers])  # 0: one system
        self._fis = distinct[0].fis
        self._param_row = (-1, np.zeros(0, np.int64))  # (batch size, system of each (b, i) row) last used

    def _param_rows(self, batch: int) -> np.ndarray:
        if self._param_row[0] != batch:
            wrong = (self._rows > 0) & (self._rows != batch)
            if wrong.any():
                raise CableMJError(f"controller holds {self._rows[wrong][0]} systems but got {batch} input rows")
            per_row = np.arange(batch)[:, None] * (self._rows > 0)
            self._param_row = (batch, np.ascontiguousarray((self._first + per_row).ravel()))
        return self._param_row[1]

    def kernel(self, batch: int):
        """The compiled form (:mod:`cable_mj.envs.compiled`): the same kernel on the same rows."""
        rows = np.arange(batch * self.n_robots)
        return _team_act, (rows, self._param_rows(batch), *self._systems, self._fis.universe, self._fis.no_fire)

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """(B, N, 4) scaled inputs -> (B, N) voltages, robot i's from row i alone."""
        self.check_inputs(inputs)
        batch, n = inputs.shape[:2]
        flat = np.ascontiguousarray(inputs, dtype=np.float64).reshape(-1, N_INPUTS)
        out = _evaluate_rows(flat, np.arange(batch * n), self._param_rows(batch), self._systems, self._fis)
        return out.reshape(batch, n)


@numba.njit(error_model="numpy", cache=True)
def _team_act(weights, inputs, volts, lo, hi):
    """:meth:`FuzzyTeamPolicy.__call__` for the robots of episodes lo..hi-1 (weights: its kernel's)."""
    batch, n = volts.shape
    flat, out = inputs.reshape((batch * n, N_INPUTS)), volts.reshape(batch * n)
    _infer_rows(lo * n, hi * n, flat, *weights, out)


def team_policy(genes: np.ndarray, params: CableParams, frame: str = "world", name: str = "gfs") -> FuzzyTeamPolicy:
    """Decentralised policy of ``params.n_robots`` robots from genes (N, 116), or one team per
    batch row (B, N, 116). A single system (1, 116) / (B, 1, 116) is the shared GFS: the one
    controller object serves every robot (each still sees only its own inputs)."""
    genes = np.asarray(genes)
    n_fis, n = genes.shape[-2], params.n_robots
    if n_fis not in (1, n):
        raise CableMJError(f"a team of {n} robots needs 1 (shared) or {n} fuzzy systems, got {n_fis}")
    controllers = [FuzzyController(genes[..., i, :], params.hold_voltage) for i in range(n_fis)]
    return FuzzyTeamPolicy(controllers * (n // n_fis), frame, name)


# -- human-readable form ---------------------------------------------------------------------------


def _rule_text(names, antecedent, consequent) -> str:
    lhs = " & ".join(f"{n}=mf{i + 1}" for n, i in zip(names, antecedent))
    return f"{lhs} -> out{consequent + 1}"


def fis_to_dict(genes: np.ndarray, frame: str = "world") -> dict:
    """One FIS as named triangles per input, output sets and readable rule rows."""
    genes = canonical(genes)
    names = INPUT_NAMES[frame]
    ins, outs = input_sets(genes), output_sets(genes)
    return {
        "inputs": {n: {f"mf{k + 1}": ins[i, k].tolist() for k in range(N_INPUT_SETS)} for i, n in enumerate(names)},
        "output": {f"out{j + 1}": outs[j].tolist() for j in range(N_OUTPUT_SETS)},
        "rules": [_rule_text(names, a, c) for a, c in zip(RULE_ANTECEDENTS, consequents(genes))],
    }


def _triangle(doc: dict, key: str, where: str) -> list[float]:
    tri = doc.get(key)
    if not (
        isinstance(tri, list)
        and len(tri) == 3
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in tri)
    ):
        raise CableMJError(f"{where}: {key} must be a triangle [a, b, c], got {tri!r}")
    return [float(v) for v in tri]


def fis_from_dict(doc: dict, frame: str = "world") -> np.ndarray:
    """Genes (116,) of a FIS written by :func:`fis_to_dict`; a clear error for anything else."""
    names = INPUT_NAMES[frame]
    try:
        ins, outs, rules = doc["inputs"], doc["output"], doc["rules"]
    except (KeyError, TypeError):
        raise CableMJError("a fuzzy system needs 'inputs', 'output' and 'rules'") from None
    genes = np.zeros(N_GENES)
    for i, n in enumerate(names):
        if not isinstance(ins, dict) or not isinstance(ins.get(n), dict):
            raise CableMJError(f"fuzzy system has no input {n!r}")
        mf1, mf2, mf3 = (_triangle(ins[n], f"mf{k}", f"input {n}") for k in (1, 2, 3))
        if mf1[:2] != [-1.0, -1.0] or mf3[1:] != [1.0, 1.0]:
            raise CableMJError(f"input {n}: mf1 must start (-1, -1, .) and mf3 end (., 1, 1)")
        genes[INPUT_POINTS][POINTS_PER_INPUT * i : POINTS_PER_INPUT * (i + 1)] = [mf1[2], *mf2, mf3[0]]
    if not isinstance(outs, dict):
        raise CableMJError("fuzzy system: 'output' must map out1..out5 to triangles")
    for j in range(N_OUTPUT_SETS):
        genes[OUTPUT_POINTS][VERTICES_PER_SET * j : VERTICES_PER_SET * (j + 1)] = _triangle(
            outs, f"out{j + 1}", "output"
        )
    expected = [_rule_text(names, a, 0).rsplit(" -> ", 1)[0] for a in RULE_ANTECEDENTS]
    if not isinstance(rules, list) or len(rules) != N_RULES:
        raise CableMJError(f"fuzzy system must list {N_RULES} rules")
    for r, (text, lhs) in enumerate(zip(rules, expected)):
        head, _, tail = str(text).partition(" -> out")
        if head != lhs or tail not in {str(j + 1) for j in range(N_OUTPUT_SETS)}:
            raise CableMJError(f"rule {r + 1} must read '{lhs} -> outK' (K = 1..5), got {text!r}")
        genes[RULE_GENES][r] = int(tail) - 1
    if not np.array_equal(canonical(genes), genes):
        raise CableMJError("fuzzy system is not in canonical form (sorted vertices, outputs ordered by peak)")
    return genes


#: Controller-file kind of a team with one system per robot, and of one system shared by all.
KINDS = ("gfs", "gfs-shared")


def load_team(path, n_robots: int | None = None, kind: str = "gfs") -> tuple[np.ndarray, str, dict]:
    """Genes (N, 116) or, for ``kind="gfs-shared"``, (1, 116), input frame and metadata of a
    saved team (of ``n_robots`` robots if given, else of the file's team size; a shared file
    serves any size)."""
    if kind not in KINDS:
        raise CableMJError(f"unknown fuzzy controller kind {kind!r}; expected one of {KINDS}")
    doc = load_controller(path, kind, n_robots)
    n_systems = 1 if kind == "gfs-shared" else doc["n_robots"] if n_robots is None else n_robots
    if n_systems is None:
        raise CableMJError(f"{show(path)}: a {kind!r} controller must give its team size (n_robots)")
    frame = doc["controller"].get("frame", "world")
    if not isinstance(frame, str) or frame not in INPUT_NAMES or (kind == "gfs-shared" and frame != "robot"):
        raise CableMJError(f"{show(path)}: input frame {frame!r} is not valid for a {kind!r} controller")
    found = systems(path, doc, n_systems)
    try:
        genes = np.stack([fis_from_dict(s, frame) for s in found])
    except CableMJError as err:
        raise CableMJError(f"{show(path)}: {err}") from None
    return genes, frame, doc.get("metadata", {})


def policy_from_file(path, params: CableParams, kind: str = "gfs") -> DecentralisedPolicy:
    """The method registry's loader: a trained ``gfs`` team for ``params.n_robots`` robots, or
    (``kind="gfs-shared"``) the shared system repeated for every robot."""
    genes, frame, _ = load_team(path, params.n_robots, kind)
    return team_policy(genes, params, frame, name=kind)


def shared_policy_from_file(path, params: CableParams) -> DecentralisedPolicy:
    """The registry's loader for ``gfs-shared``: one system serving a team of any size."""
    return policy_from_file(path, params, "gfs-shared")
