"""The closed-loop evaluator: run a batch of episodes and score them (CONTRACT, SPEC §5).

Every episode starts at ``home``; each control period the policy sees ``scaled_inputs`` of the
current state, its voltages are clipped to the motor limit (disabled motors get 0 V) and held
for ``substeps`` physics steps. Two interchangeable backends advance the physics:

- ``twin``: the analytic twin, one numba kernel that advances every episode by one control
  period and updates its metrics after each physics step, so memory stays O(B);
- ``mujoco``: real MuJoCo, batched across threads with ``mujoco.rollout``; the states of each
  control period are read back and fed to the *same* per-step metric update.

Metrics per physics step j (t_j = j h), with dist_j the object-target distance after step j:
cost = sum_j dist_j h up to t_end + 50 (T - t_end) (Eqn 2); t_end is T, or the step after which
a cable first exceeded its break length (the episode stops there); arrival = first t_j within
the arrival radius; success = not broken and within the radius for every t_j in [T - hold, T];
settling = start of the final stretch within the radius; sse = dist at t_end. Step 0 (the
start) counts for arrival and settling, not for the cost.
"""

from __future__ import annotations

import dataclasses
import os
import sys

import mujoco
import numba
import numpy as np
from mujoco import rollout as mj_rollout
from tqdm import tqdm

from cable_mj.errors import CableMJError
from cable_mj.model import build_model
from cable_mj.observations import scaled_inputs
from cable_mj.params import CableParams
from cable_mj.scenarios import check_targets
from cable_mj.twin import H, L_BREAK, Twin, TwinState, check_volts, kernel_threads, pack_constants, step_one

BACKENDS = ("twin", "mujoco")
#: Eqn 2's weight on the time an episode lost to a broken cable, per second.
BREAK_PENALTY = 50.0

# Columns of the per-episode metric accumulator. Step indices are stored as exact floats;
# -1 means "not yet" (END: still running; ARRIVE: never arrived; SETTLE: outside the radius now).
COST, END, ARRIVE, SETTLE, DIST = range(5)


@dataclasses.dataclass
class Episodes:
    """One entry per episode, all numpy arrays of shape (B,); ``trajectories`` only with record=True."""

    cost: np.ndarray
    t_end: np.ndarray
    broken: np.ndarray
    arrived: np.ndarray
    arrival_time: np.ndarray
    success: np.ndarray
    settling_time: np.ndarray
    sse: np.ndarray
    trajectories: dict | None = None


# -- metrics (shared by both backends) ---------------------------------------------------------

@numba.njit(cache=True)
def record_step(acc, j, dist, longest, break_length, radius, h):
    """Fold physics step ``j``'s distance and longest cable into one episode's accumulator row.

    Returns True when a cable broke at this step (the episode ends here)."""
    acc[DIST] = dist
    acc[COST] += dist * h
    if dist <= radius:
        if acc[ARRIVE] < 0:
            acc[ARRIVE] = j
        if acc[SETTLE] < 0:
            acc[SETTLE] = j
    else:
        acc[SETTLE] = -1.0
    if longest > break_length:
        acc[END] = j
        return True
    return False


@numba.njit(cache=True)
def _record_chunk(acc, first_step, dist, longest, break_length, radius, h):
    """``record_step`` over a (B, S) block of steps numbered from ``first_step``, skipping ended episodes."""
    for b in range(acc.shape[0]):
        if acc[b, END] >= 0:
            continue
        for s in range(dist.shape[1]):
            if record_step(acc[b], first_step + s, dist[b, s], longest[b, s], break_length, radius, h):
                break


def _new_accumulator(start_dist: np.ndarray, radius: float) -> np.ndarray:
    """Accumulator rows for episodes at step 0: a target within the radius of home counts as reached."""
    acc = np.zeros((len(start_dist), 5))
    acc[:, END] = -1.0
    inside = start_dist <= radius
    acc[:, ARRIVE] = np.where(inside, 0.0, -1.0)
    acc[:, SETTLE] = acc[:, ARRIVE]
    acc[:, DIST] = start_dist
    return acc


def _finish(params: CableParams, acc: np.ndarray, trajectories: dict | None) -> Episodes:
    """Turn the accumulator into the contract's per-episode metrics."""
    h, n_steps = params.timestep, params.n_physics_steps
    hold_steps = int(round(params.hold_s / h))
    broken = acc[:, END] >= 0
    t_end = np.where(broken, acc[:, END], n_steps) * h
    arrived = acc[:, ARRIVE] >= 0
    success = ~broken & (acc[:, SETTLE] >= 0) & (acc[:, SETTLE] <= n_steps - hold_steps)
    return Episodes(
        cost=acc[:, COST] + BREAK_PENALTY * (params.episode_s - t_end),
        t_end=t_end,
        broken=broken,
        arrived=arrived,
        arrival_time=np.where(arrived, acc[:, ARRIVE] * h, np.nan),
        success=success,
        settling_time=np.where(success, acc[:, SETTLE] * h, np.nan),
        sse=acc[:, DIST].copy(),
        trajectories=trajectories,
    )


# -- robot layouts -----------------------------------------------------------------------------

@dataclasses.dataclass
class _Layouts:
    """The batch's robot layouts: one ``CableParams`` per distinct layout and, per episode, its
    layout index, robots (B, N, 2) and home state (each layout has its own equilibrium)."""

    params: list[CableParams]
    index: np.ndarray
    robots: np.ndarray
    home_obj: np.ndarray
    home_reel: np.ndarray


def _layouts(params: CableParams, robots, batch: int) -> _Layouts:
    if robots is None:
        distinct, index = [params], np.zeros(batch, dtype=int)
    else:
        robots = np.asarray(robots, dtype=float)
        if robots.shape != (batch, params.n_robots, 2):
            raise CableMJError(f"robots must have shape ({batch}, {params.n_robots}, 2), got {robots.shape}")
        rows, index = np.unique(robots.reshape(batch, -1), axis=0, return_inverse=True)
        distinct = [params.replace(robot_positions=tuple(map(tuple, r.reshape(-1, 2)))) for r in rows]
    index = index.reshape(batch)
    return _Layouts(
        params=distinct, index=index,
        robots=np.ascontiguousarray(np.stack([p.robots for p in distinct])[index]),
        home_obj=np.stack([p.home_object_position for p in distinct])[index],
        home_reel=np.stack([p.home_reel_lengths for p in distinct])[index])


def _check_shape(targets) -> np.ndarray:
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 2 or targets.shape[1] != 2 or len(targets) == 0:
        raise CableMJError(f"targets must be a non-empty (B, 2) array of [x, y], got shape {targets.shape}")
    return np.ascontiguousarray(targets)


def _check_workspace(layouts: _Layouts, targets: np.ndarray) -> None:
    """Each target must lie inside its own layout's workspace (one-line error otherwise)."""
    for u, layout in enumerate(layouts.params):
        rows = np.flatnonzero(layouts.index == u)
        try:
            check_targets(layout, targets[rows])
        except CableMJError as err:
            if len(layouts.params) == 1:
                raise
            raise CableMJError(f"robot layout of episode {rows[0]}: {err}") from None


def disabled_mask(n_robots: int, robots, batch: int) -> np.ndarray:
    """(B, N) ``disabled`` mask with the motors of ``robots`` dead in every episode."""
    mask = np.zeros((batch, n_robots), dtype=bool)
    for i in robots:
        if not 0 <= i < n_robots:
            raise CableMJError(f"disabled robot {i}: robot index must be in 0..{n_robots - 1}")
        mask[:, i] = True
    return mask


def _check_disabled(disabled, shape: tuple[int, int]) -> np.ndarray:
    if disabled is None:
        return np.zeros(shape, dtype=bool)
    disabled = np.asarray(disabled)
    if disabled.shape != shape or disabled.dtype != bool:
        raise CableMJError(f"disabled must be a boolean array of shape {shape}, got {disabled.dtype} {disabled.shape}")
    return disabled


# -- backends ----------------------------------------------------------------------------------

@numba.njit(cache=True)
def _period_one(c, robots, target, obj_pos, obj_vel, reel_pos, reel_vel, volts, first_step, substeps, radius,
                acc):
    """One control period of one running episode: ``substeps`` twin steps, metrics after each.

    An episode whose cable breaks stops at that step, so its state stays frozen there."""
    n = robots.shape[0]
    of = np.empty(2)
    rf = np.empty(n)
    tn = np.empty(n)
    for s in range(substeps):
        longest = step_one(c, robots, obj_pos, obj_vel, reel_pos, reel_vel, volts, of, rf, tn)
        dx, dy = obj_pos[0] - target[0], obj_pos[1] - target[1]
        dist = np.sqrt(dx * dx + dy * dy)
        if record_step(acc, first_step + s, dist, longest, c[L_BREAK], radius, c[H]):
            return


@numba.njit(cache=True, parallel=True)
def _advance_twin(c, robots, targets, obj_pos, obj_vel, reel_pos, reel_vel, volts, first_step, substeps, radius,
                  acc):
    """One control period of every running episode, episodes spread over numba's threads.

    Compiled as a parallel loop even when run on one thread: the parfor's no-alias arrays make
    it about twice as fast as the same loop compiled serially."""
    for b in numba.prange(acc.shape[0]):
        if acc[b, END] < 0:
            _period_one(c, robots[b], targets[b], obj_pos[b], obj_vel[b], reel_pos[b], reel_vel[b], volts[b],
                        first_step, substeps, radius, acc[b])


class _TwinSim:
    """The analytic twin over the whole batch, on ``threads`` of numba's threads (all by default;
    one for a small batch)."""

    def __init__(self, params: CableParams, layouts: _Layouts, targets: np.ndarray, threads: int | None):
        self.params, self.robots, self.targets = params, layouts.robots, targets
        self.threads = threads
        self.constants = pack_constants(params)
        self.state = TwinState(obj_pos=layouts.home_obj.copy(), obj_vel=np.zeros_like(layouts.home_obj),
                               reel_pos=layouts.home_reel.copy(), reel_vel=np.zeros_like(layouts.home_reel),
                               broken=np.zeros(len(targets), dtype=bool))

    def current(self) -> TwinState:
        return self.state

    def advance(self, volts: np.ndarray, first_step: int, acc: np.ndarray) -> None:
        s = self.state
        with kernel_threads(len(acc), self.threads):
            _advance_twin(self.constants, self.robots, self.targets, s.obj_pos, s.obj_vel, s.reel_pos, s.reel_vel,
                          volts, first_step, self.params.substeps, self.params.arrival_radius, acc)

    def close(self) -> None:
        """Nothing to release (the twin holds no threads or native handles)."""


class _MujocoSim:
    """Real MuJoCo, one ``mujoco.rollout`` call per control period on a persistent thread pool.

    The full-physics states of the period come back as a (B, substeps, nstate) block, which is
    turned into distances and cable lengths for ``record_step``. An episode that broke restarts
    every later period from its break-step state and is ignored by the metrics, so it stays
    frozen there as in the twin."""

    SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS

    def __init__(self, params: CableParams, layouts: _Layouts, targets: np.ndarray, threads: int | None):
        self.params, self.twin = params, Twin(params)
        distinct = [build_model(p) for p in layouts.params]
        self.models = [distinct[i] for i in layouts.index]
        threads = os.cpu_count() if threads is None else threads
        # nthread=0 runs on the calling thread: the honest single-thread figure.
        self.pool = mj_rollout.Rollout(nthread=threads if threads > 1 else 0)
        self.datas = [mujoco.MjData(distinct[0]) for _ in range(threads)]
        self.start = np.stack([self._home_state(m) for m in distinct])[layouts.index]
        self.nq = distinct[0].nq
        b, sub = len(targets), params.substeps
        self.block = np.empty((b, sub, self.start.shape[1]))
        self.ctrl = np.empty((b, sub, distinct[0].nu))
        # per physics step of a block, flattened to (B * substeps, ...)
        self.block_targets = np.repeat(targets, sub, axis=0)
        self.block_robots = np.repeat(layouts.robots, sub, axis=0)

    def _home_state(self, model: mujoco.MjModel) -> np.ndarray:
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
        out = np.empty(mujoco.mj_stateSize(model, self.SPEC))
        mujoco.mj_getState(model, data, out, self.SPEC)
        return out

    def _as_twin(self, states: np.ndarray) -> TwinState:
        """Full-physics state rows (..., nstate) as a TwinState. The state starts [time, qpos, qvel];
        every joint is a slide, so qvel has qpos's layout [x, y, p_0..p_{N-1}]."""
        qpos = states[..., 1:1 + self.nq].reshape(-1, self.nq)
        qvel = states[..., 1 + self.nq:1 + 2 * self.nq].reshape(-1, self.nq)
        return TwinState(obj_pos=qpos[:, :2], obj_vel=qvel[:, :2], reel_pos=qpos[:, 2:], reel_vel=qvel[:, 2:],
                         broken=np.zeros(len(qpos), dtype=bool))

    def current(self) -> TwinState:
        return self._as_twin(self.start)

    def advance(self, volts: np.ndarray, first_step: int, acc: np.ndarray) -> None:
        b, sub = self.block.shape[:2]
        self.ctrl[:] = volts[:, None, :]
        self.pool.rollout(self.models, self.datas, self.start, self.ctrl, skip_checks=True, nstep=sub,
                          control_spec=mujoco.mjtState.mjSTATE_CTRL.value, state=self.block)
        flat = self._as_twin(self.block)
        dist = np.linalg.norm(flat.obj_pos - self.block_targets, axis=1).reshape(b, sub)
        longest = self.twin.cable_lengths(flat, self.block_robots).max(axis=1)
        running = acc[:, END] < 0
        _record_chunk(acc, first_step, dist, longest.reshape(b, sub), self.params.break_length,
                      self.params.arrival_radius, self.params.timestep)
        last = np.where(acc[:, END] < 0, sub - 1, acc[:, END] - first_step).astype(int)
        self.start[running] = self.block[running, last[running]]

    def close(self) -> None:
        self.pool.close()


_SIMS = {"twin": _TwinSim, "mujoco": _MujocoSim}


# -- the loop ----------------------------------------------------------------------------------

def _command(params: CableParams, policy, inputs: np.ndarray, disabled: np.ndarray) -> np.ndarray:
    """The policy's voltages, checked, clipped to the motor limit, 0 V for disabled motors."""
    volts = check_volts(policy(inputs), disabled.shape)
    volts = np.clip(volts, -params.max_voltage, params.max_voltage)
    volts[disabled] = 0.0
    return volts


class _Recorder:
    """Control-rate samples k = 0..K at t_k = k * control_period: the state at t_k and the voltage
    in effect from t_k (at T, the last command, still held)."""

    def __init__(self, params: CableParams, targets: np.ndarray, robots: np.ndarray):
        b, n, s = len(targets), params.n_robots, params.n_control_steps + 1
        self.twin, self.robots = Twin(params), robots
        self.data = {"time": np.arange(s) * params.control_period, "obj_pos": np.empty((b, s, 2)),
                     "dist": np.empty((b, s)), "volts": np.empty((b, s, n)), "tension": np.empty((b, s, n)),
                     "target": targets.copy()}

    def sample(self, k: int, state: TwinState, volts: np.ndarray) -> None:
        d = self.data
        d["obj_pos"][:, k] = state.obj_pos
        d["dist"][:, k] = np.linalg.norm(state.obj_pos - d["target"], axis=1)
        d["volts"][:, k] = volts
        d["tension"][:, k] = self.twin.tensions(state, self.robots)


def run_episodes(params: CableParams, policy, targets, *, backend: str = "twin", robots=None, disabled=None,
                 record: bool = False, progress: bool = False, threads: int | None = None) -> Episodes:
    """Run one closed-loop episode per target row and score it (see the module docstring).

    ``robots`` (B, N, 2) gives per-episode layouts, ``disabled`` (B, N) motors held at 0 V,
    ``threads`` the worker threads (default: every core)."""
    if backend not in _SIMS:
        raise CableMJError(f"unknown backend {backend!r}; expected one of {BACKENDS}")
    if threads is not None and (not isinstance(threads, (int, np.integer)) or threads < 1):
        raise CableMJError(f"threads must be a positive integer, got {threads!r}")
    targets = _check_shape(targets)
    batch = len(targets)
    layouts = _layouts(params, robots, batch)
    _check_workspace(layouts, targets)
    disabled = _check_disabled(disabled, (batch, params.n_robots))
    acc = _new_accumulator(np.linalg.norm(layouts.home_obj - targets, axis=1), params.arrival_radius)
    recorder = _Recorder(params, targets, layouts.robots) if record else None
    sim = _SIMS[backend](params, layouts, targets, threads)
    volts = np.zeros(disabled.shape)  # the command in effect; recorded once more at T
    try:
        for k in tqdm(range(params.n_control_steps), disable=not progress, file=sys.stderr, unit="step",
                      desc=f"{backend} x{batch}"):
            state = sim.current()
            inputs = scaled_inputs(params, layouts.robots, state.obj_pos, state.obj_vel, targets,
                                   frame=policy.frame, center=layouts.home_obj)
            volts = _command(params, policy, inputs, disabled)
            if recorder:
                recorder.sample(k, state, volts)
            sim.advance(volts, k * params.substeps + 1, acc)
        if recorder:
            recorder.sample(params.n_control_steps, sim.current(), volts)
    finally:
        sim.close()
    return _finish(params, acc, recorder.data if recorder else None)


# -- reporting ---------------------------------------------------------------------------------

def _stat(values: np.ndarray, fn) -> float | None:
    """``fn`` over the finite values, None when there are none (JSON has no NaN)."""
    values = values[np.isfinite(values)]
    return float(fn(values)) if len(values) else None


def summarize(episodes: Episodes) -> dict:
    """SPEC §5's per-method figures: counts out of n, arrival times, Eqn 2 cost, steady-state error."""
    return {
        "n": int(len(episodes.cost)),
        "successes": int(episodes.success.sum()),
        "arrivals": int(episodes.arrived.sum()),
        "broken": int(episodes.broken.sum()),
        "mean_arrival_s": _stat(episodes.arrival_time, np.mean),
        "max_arrival_s": _stat(episodes.arrival_time, np.max),
        "mean_settling_s": _stat(episodes.settling_time, np.mean),
        "mean_cost": _stat(episodes.cost, np.mean),
        "mean_sse_m": _stat(episodes.sse, np.mean),
        "max_sse_m": _stat(episodes.sse, np.max),
    }


def episode_rows(episodes: Episodes, targets: np.ndarray) -> list[dict]:
    """One JSON-ready dict per episode (NaN -> None)."""
    def num(x) -> float | None:
        return float(x) if np.isfinite(x) else None

    return [{"target": [float(t[0]), float(t[1])], "success": bool(episodes.success[b]),
             "arrived": bool(episodes.arrived[b]), "arrival_s": num(episodes.arrival_time[b]),
             "cost": num(episodes.cost[b]), "sse_m": num(episodes.sse[b]), "broken": bool(episodes.broken[b]),
             "t_end": num(episodes.t_end[b]), "settling_s": num(episodes.settling_time[b])}
            for b, t in enumerate(np.asarray(targets))]
