"""The analytic twin: the physics of docs/physics.md in plain equations, batched and JIT-compiled.

The equations and the step (MuJoCo's exact ``implicitfast`` step, reel travel stop included)
are written out in :mod:`cable_mj.physics.kernels`; this module is their Python face: the constants a
kernel reads, a batch of states, and :class:`Twin`, which advances, measures and differentiates
states one physics step at a time (what the cross-checks against MuJoCo use). The closed loop
(controllers, scoring, resets) is :class:`cable_mj.envs.batch.BatchEnv`, on the same kernels.
"""

from __future__ import annotations

import contextlib
import dataclasses

import numba
import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.physics import kernels
from cable_mj.physics.model import REEL_LIMIT_SOLIMP, REEL_LIMIT_SOLREF
from cable_mj.physics.params import CableParams


def pack_constants(params: CableParams) -> np.ndarray:
    """The scalars the kernels need, as one float64 column (``kernels.N_CONSTANTS``,)."""
    timeconst, dampratio = REEL_LIMIT_SOLREF
    d = REEL_LIMIT_SOLIMP[0]  # constant impedance: solimp d0 == dwidth
    dwidth = REEL_LIMIT_SOLIMP[1]
    h, m, mr = params.timestep, params.mass, params.reel_mass
    gain, bemf = params.motor_gain, params.motor_damping
    c = np.zeros(kernels.N_CONSTANTS)
    c[kernels.K], c[kernels.L0], c[kernels.MASS] = params.stiffness, params.rest_length, m
    c[kernels.TABLE_C], c[kernels.REEL_M] = params.table_damping, mr
    c[kernels.GAIN], c[kernels.BEMF] = gain, bemf
    c[kernels.P_MIN], c[kernels.P_MAX] = params.reel_min, params.reel_max
    c[kernels.LIM_D] = d
    c[kernels.LIM_K] = 1.0 / (dwidth * dwidth * timeconst * timeconst * dampratio * dampratio)
    c[kernels.LIM_B] = 2.0 / (dwidth * timeconst)
    c[kernels.H], c[kernels.V_MAX], c[kernels.L_BREAK] = h, params.max_voltage, params.break_length
    # implicit velocity updates v' = v + h f / (m + h b), as v + scale * f (or * a for the reel)
    c[kernels.SCALE_OBJ] = h / (m + h * params.table_damping)
    c[kernels.SCALE_REEL] = h * mr / (mr + h * bemf)
    # the motor as an electrical circuit, from F = K I, I = (V - K v) / R: K = bemf / gain, 1/R = gain^2 / bemf
    c[kernels.EMF_K] = bemf / gain
    c[kernels.INV_R] = gain * gain / bemf
    return c


#: Below this batch size waking numba's worker threads costs more than it saves (tens of
#: microseconds on idle cores, milliseconds on busy ones, against ~0.02 us per episode-step).
PARALLEL_MIN_BATCH = 128


@contextlib.contextmanager
def kernel_threads(batch: int, threads: int | None = None):
    """Run the enclosed parallel kernels on ``threads`` numba threads (default all), one for a small batch."""
    most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]  # set at numba's import
    wanted = 1 if batch < PARALLEL_MIN_BATCH else min(threads or most, most)
    previous = numba.get_num_threads()
    if wanted == previous:  # most periods: no change, and setting the count is not free
        yield
        return
    numba.set_num_threads(wanted)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


@dataclasses.dataclass
class TwinState:
    """A batch of system states, batch first: object (B, 2), reels (B, N); ``broken`` (B,).

    The one state type of the project: both backends of the batched environment report it."""

    obj_pos: np.ndarray
    obj_vel: np.ndarray
    reel_pos: np.ndarray
    reel_vel: np.ndarray
    broken: np.ndarray

    @property
    def batch(self) -> int:
        return self.obj_pos.shape[0]

    def copy(self) -> TwinState:
        return TwinState(*(a.copy() for a in dataclasses.astuple(self)))


def check_volts(volts: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Voltages as float64 of exactly ``shape`` (no broadcasting: one value for a whole team is
    a mistake, not a command), numbers only, finite; else a one-line error."""
    array = np.asarray(volts)
    if array.dtype.kind not in "iuf":
        raise CableMJError(f"voltages must be numbers, got an array of {array.dtype}")
    if array.shape != shape:
        raise CableMJError(f"voltages must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise CableMJError("voltage command contains NaN or infinity")
    return np.ascontiguousarray(array, dtype=np.float64)


def cable_lengths(robots: np.ndarray, obj_pos: np.ndarray, reel_pos: np.ndarray) -> np.ndarray:
    """ell_i = |r_i - r_B| + p_i, (B, N), for robots (N, 2) or (B, N, 2)."""
    return np.linalg.norm(robots - obj_pos[:, None, :], axis=-1) + reel_pos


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
        return cable_lengths(self.robots_for(state.batch, robots), state.obj_pos, state.reel_pos)

    def tensions(self, state: TwinState, robots: np.ndarray | None = None) -> np.ndarray:
        stretch = self.cable_lengths(state, robots) - self.params.rest_length
        return self.params.stiffness * np.maximum(stretch, 0.0)

    def _columns(self, batch: int, robots) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constants (NC, B) and robot coordinates (N, B) x2 in the kernels' layout."""
        r = self.robots_for(batch, robots)
        c = np.ascontiguousarray(np.broadcast_to(self.constants[:, None], (kernels.N_CONSTANTS, batch)))
        return c, np.ascontiguousarray(r[..., 0].T), np.ascontiguousarray(r[..., 1].T)

    def accelerations(self, state: TwinState, volts, robots=None) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time accelerations (MuJoCo's ``qacc``): object (B, 2), reels (B, N)."""
        b, n = state.batch, self.params.n_robots
        volts = check_volts(volts, (b, n))
        c, rx, ry = self._columns(b, robots)
        obj_acc, reel_acc = np.empty((2, b)), np.empty((n, b))
        kernels.accelerations(
            c,
            rx,
            ry,
            *_soa(state),
            np.ascontiguousarray(volts.T),
            obj_acc,  # type: ignore[call-arg]
            reel_acc,
        )  # (a numba dispatcher: its signature is the kernel's)
        return obj_acc.T.copy(), reel_acc.T.copy()

    def step(self, state: TwinState, volts, nsteps: int = 1, robots=None) -> TwinState:
        """Advance every unbroken system ``nsteps`` physics steps in place, holding ``volts``.

        A system whose cable breaks stops at that step and is flagged in ``state.broken``."""
        b, n = state.batch, self.params.n_robots
        volts = check_volts(volts, (b, n))
        c, rx, ry = self._columns(b, robots)
        x, y, vx, vy, p, v = _soa(state)
        dx, dy, reach = (np.empty((n, b)) for _ in range(3))
        kernels.geometry(rx, ry, x, y, dx, dy, reach)
        live = ~state.broken
        acc = np.zeros((kernels.N_ACCUMULATORS, b))
        acc[kernels.END] = -1.0
        zeros = np.zeros(b, dtype=np.int64)
        with kernel_threads(b):
            kernels.advance(
                c,
                rx,
                ry,
                np.zeros(b),
                np.zeros(b),
                x,
                y,
                vx,
                vy,
                p,
                v,
                dx,
                dy,
                reach,
                np.ascontiguousarray(volts.T),
                np.ones((n, b)),
                live,
                zeros,
                zeros,
                int(nsteps),
                0.0,
                acc,
                np.empty(b),
                np.empty(b),
                np.empty(b),
            )
        state.obj_pos[:] = np.stack([x, y], axis=1)
        state.obj_vel[:] = np.stack([vx, vy], axis=1)
        state.reel_pos[:], state.reel_vel[:] = p.T, v.T
        state.broken |= ~live
        return state


def _soa(state: TwinState) -> tuple[np.ndarray, ...]:
    """The state as the kernels' contiguous rows: x, y, vx, vy (B,), p, v (N, B) (copies)."""
    return (
        np.ascontiguousarray(state.obj_pos[:, 0]),
        np.ascontiguousarray(state.obj_pos[:, 1]),
        np.ascontiguousarray(state.obj_vel[:, 0]),
        np.ascontiguousarray(state.obj_vel[:, 1]),
        np.ascontiguousarray(state.reel_pos.T),
        np.ascontiguousarray(state.reel_vel.T),
    )
