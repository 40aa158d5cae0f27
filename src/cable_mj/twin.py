"""The analytic twin: SPEC §1's physics in plain equations, batched and JIT-compiled.

Per system, with u_i the unit vector from the object to robot i and ell_i = |r_i - r_B| + p_i:

    T_i          = k max(ell_i - l0, 0)                     (cables pull, never push)
    m  a_B       = sum_i T_i u_i - c v_B                    (Eqn 1 as decoded in SPEC §1)
    m_r a_p,i    = (F_stall / V_max) V_i - (F_stall / v_free) v_p,i - T_i + F_limit,i

and one step is MuJoCo's ``implicitfast`` step for this model: every velocity-linear force
(back-EMF, table resistance) is implicit, ``v' = v + h f / (m + h b)``, then ``q' = q + h v'``.

The reel travel stop (``reel_min`` <= p <= ``reel_max``) is MuJoCo's soft joint limit written
out: for a single constraint on a diagonal mass matrix, MuJoCo's solver returns exactly
``a = d a_ref + (1 - d) a_free`` with ``a_ref = -b_ref v - k_ref d r`` whenever that pushes
away from the stop, so the twin applies that formula with the model's solref/solimp. A cable
breaks when ell_i > ``break_length``; the twin reports it and the caller ends the episode.
"""

from __future__ import annotations

import contextlib
import dataclasses

import numba
import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.model import REEL_LIMIT_SOLIMP, REEL_LIMIT_SOLREF
from cable_mj.params import CableParams

# Index of each constant in the packed vector the kernels read.
K, L0, MASS, TABLE_C, REEL_M, GAIN, BEMF, P_MIN, P_MAX, LIM_D, LIM_K, LIM_B, H, V_MAX, L_BREAK = range(15)


def pack_constants(params: CableParams) -> np.ndarray:
    """The scalars the kernels need, as one float64 vector."""
    timeconst, dampratio = REEL_LIMIT_SOLREF
    d = REEL_LIMIT_SOLIMP[0]  # constant impedance: solimp d0 == dwidth
    dwidth = REEL_LIMIT_SOLIMP[1]
    c = np.zeros(15)
    c[K], c[L0], c[MASS], c[TABLE_C] = params.stiffness, params.rest_length, params.mass, params.table_damping
    c[REEL_M], c[GAIN], c[BEMF] = params.reel_mass, params.motor_gain, params.motor_damping
    c[P_MIN], c[P_MAX] = params.reel_min, params.reel_max
    c[LIM_D] = d
    c[LIM_K] = 1.0 / (dwidth * dwidth * timeconst * timeconst * dampratio * dampratio)
    c[LIM_B] = 2.0 / (dwidth * timeconst)
    c[H], c[V_MAX], c[L_BREAK] = params.timestep, params.max_voltage, params.break_length
    return c


@numba.njit(cache=True, fastmath=False)
def forces_one(c, robots, obj_pos, obj_vel, reel_pos, reel_vel, volts, obj_force, reel_force, tension):
    """Smooth forces (no limit) on one system; fills obj_force (2,), reel_force (N,), tension (N,).

    Returns the longest cable length, for the break check."""
    n = robots.shape[0]
    obj_force[0] = -c[TABLE_C] * obj_vel[0]
    obj_force[1] = -c[TABLE_C] * obj_vel[1]
    longest = 0.0
    for i in range(n):
        dx = robots[i, 0] - obj_pos[0]
        dy = robots[i, 1] - obj_pos[1]
        reach = np.sqrt(dx * dx + dy * dy)
        ell = reach + reel_pos[i]
        if ell > longest:
            longest = ell
        t = c[K] * (ell - c[L0]) if ell > c[L0] else 0.0
        tension[i] = t
        obj_force[0] += t * dx / reach
        obj_force[1] += t * dy / reach
        v = min(max(volts[i], -c[V_MAX]), c[V_MAX])
        reel_force[i] = c[GAIN] * v - c[BEMF] * reel_vel[i] - t
    return longest


@numba.njit(cache=True, fastmath=False)
def limit_acceleration(c, p, v, a_free):
    """Reel acceleration with MuJoCo's soft travel stop applied (see module docstring)."""
    d = c[LIM_D]
    r = p - c[P_MIN]
    if r < 0.0:
        a_ref = -c[LIM_B] * v - c[LIM_K] * d * r
        if a_ref > a_free:
            return d * a_ref + (1.0 - d) * a_free
    r = c[P_MAX] - p
    if r < 0.0:  # upper stop: constraint coordinate is -p
        a_ref = -c[LIM_B] * (-v) - c[LIM_K] * d * r
        if a_ref > -a_free:
            return -(d * a_ref + (1.0 - d) * (-a_free))
    return a_free


@numba.njit(cache=True, fastmath=False)
def step_one(c, robots, obj_pos, obj_vel, reel_pos, reel_vel, volts, obj_force, reel_force, tension):
    """Advance one system by one implicitfast step in place; returns the longest cable length
    *after* the step (the break check MuJoCo's state would give)."""
    h = c[H]
    forces_one(c, robots, obj_pos, obj_vel, reel_pos, reel_vel, volts, obj_force, reel_force, tension)
    m = c[MASS]
    scale_obj = h / (m + h * c[TABLE_C])
    for k in range(2):
        obj_vel[k] += scale_obj * obj_force[k]
        obj_pos[k] += h * obj_vel[k]
    mr = c[REEL_M]
    scale_reel = h * mr / (mr + h * c[BEMF])
    n = robots.shape[0]
    for i in range(n):
        a = limit_acceleration(c, reel_pos[i], reel_vel[i], reel_force[i] / mr)
        reel_vel[i] += scale_reel * a
        reel_pos[i] += h * reel_vel[i]
    longest = 0.0
    for i in range(n):
        dx = robots[i, 0] - obj_pos[0]
        dy = robots[i, 1] - obj_pos[1]
        ell = np.sqrt(dx * dx + dy * dy) + reel_pos[i]
        if ell > longest:
            longest = ell
    return longest


@numba.njit(cache=True, parallel=True)
def _step_batch(c, robots, obj_pos, obj_vel, reel_pos, reel_vel, volts, nsteps, broken):
    b_count, n = reel_pos.shape
    for b in numba.prange(b_count):
        if broken[b]:
            continue
        of = np.empty(2)
        rf = np.empty(n)
        tn = np.empty(n)
        for _ in range(nsteps):
            if step_one(c, robots[b], obj_pos[b], obj_vel[b], reel_pos[b], reel_vel[b], volts[b], of, rf, tn) \
                    > c[L_BREAK]:
                broken[b] = True
                break


@numba.njit(cache=True)
def _accelerations_batch(c, robots, obj_pos, obj_vel, reel_pos, reel_vel, volts, obj_acc, reel_acc, tension):
    b_count, n = reel_pos.shape
    of = np.empty(2)
    rf = np.empty(n)
    for b in range(b_count):
        forces_one(c, robots[b], obj_pos[b], obj_vel[b], reel_pos[b], reel_vel[b], volts[b], of, rf, tension[b])
        obj_acc[b, 0] = of[0] / c[MASS]
        obj_acc[b, 1] = of[1] / c[MASS]
        for i in range(n):
            reel_acc[b, i] = limit_acceleration(c, reel_pos[b, i], reel_vel[b, i], rf[i] / c[REEL_M])


#: Below this batch size waking numba's worker threads costs more than it saves (tens of
#: microseconds on idle cores, milliseconds on busy ones, against ~0.1 us per episode-step).
PARALLEL_MIN_BATCH = 128


@contextlib.contextmanager
def kernel_threads(batch: int, threads: int | None = None):
    """Run the enclosed parallel kernels on ``threads`` numba threads (default all), one for a small batch."""
    most = numba.config.NUMBA_NUM_THREADS
    wanted = 1 if batch < PARALLEL_MIN_BATCH else min(threads or most, most)
    previous = numba.get_num_threads()
    numba.set_num_threads(wanted)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


@dataclasses.dataclass
class TwinState:
    """A batch of system states. Shapes: positions/velocities (B, 2) for the object, (B, N) for reels."""

    obj_pos: np.ndarray
    obj_vel: np.ndarray
    reel_pos: np.ndarray
    reel_vel: np.ndarray
    broken: np.ndarray

    @property
    def batch(self) -> int:
        return self.obj_pos.shape[0]

    def copy(self) -> "TwinState":
        return TwinState(*(a.copy() for a in dataclasses.astuple(self)))


def check_volts(volts: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Voltages as float64 of the expected shape, or a one-line error for NaN/inf/wrong shape."""
    volts = np.asarray(volts, dtype=np.float64)
    if volts.shape != shape:
        try:
            volts = np.broadcast_to(volts, shape)
        except ValueError:
            raise CableMJError(f"voltages must have shape {shape}, got {volts.shape}") from None
    if not np.all(np.isfinite(volts)):
        raise CableMJError("voltage command contains NaN or infinity")
    return np.ascontiguousarray(volts)


class Twin:
    """Batched analytic model of one robot layout (or one layout per batch row)."""

    def __init__(self, params: CableParams):
        self.params = params
        self.constants = pack_constants(params)

    def robots_for(self, batch: int, robots: np.ndarray | None = None) -> np.ndarray:
        """Robot positions broadcast to (B, N, 2)."""
        r = self.params.robots if robots is None else np.asarray(robots, dtype=np.float64)
        return np.ascontiguousarray(np.broadcast_to(r, (batch, self.params.n_robots, 2)))

    def home(self, batch: int) -> TwinState:
        p = self.params
        return TwinState(
            obj_pos=np.tile(p.home_object_position, (batch, 1)),
            obj_vel=np.zeros((batch, 2)),
            reel_pos=np.tile(p.home_reel_lengths, (batch, 1)),
            reel_vel=np.zeros((batch, p.n_robots)),
            broken=np.zeros(batch, dtype=bool),
        )

    def cable_lengths(self, state: TwinState, robots: np.ndarray | None = None) -> np.ndarray:
        r = self.robots_for(state.batch, robots)
        return np.linalg.norm(r - state.obj_pos[:, None, :], axis=-1) + state.reel_pos

    def tensions(self, state: TwinState, robots: np.ndarray | None = None) -> np.ndarray:
        stretch = self.cable_lengths(state, robots) - self.params.rest_length
        return self.params.stiffness * np.maximum(stretch, 0.0)

    def accelerations(self, state: TwinState, volts, robots=None) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time accelerations (MuJoCo's ``qacc``): object (B, 2), reels (B, N)."""
        b, n = state.batch, self.params.n_robots
        volts = check_volts(volts, (b, n))
        obj_acc, reel_acc, tension = np.empty((b, 2)), np.empty((b, n)), np.empty((b, n))
        _accelerations_batch(self.constants, self.robots_for(b, robots), state.obj_pos, state.obj_vel,
                             state.reel_pos, state.reel_vel, volts, obj_acc, reel_acc, tension)
        return obj_acc, reel_acc

    def step(self, state: TwinState, volts, nsteps: int = 1, robots=None) -> TwinState:
        """Advance every unbroken system ``nsteps`` physics steps in place, holding ``volts``.

        A system whose cable breaks stops at that step and is flagged in ``state.broken``."""
        b, n = state.batch, self.params.n_robots
        volts = check_volts(volts, (b, n))
        with kernel_threads(b):
            _step_batch(self.constants, self.robots_for(b, robots), state.obj_pos, state.obj_vel, state.reel_pos,
                        state.reel_vel, volts, int(nsteps), state.broken)
        return state
