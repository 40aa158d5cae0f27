"""The oracle: a centralised controller with the full state and the known model.

**The one declared exception to decentralisation.** Every other policy of the project is a
:class:`~cable_mj.envs.policy.DecentralisedPolicy` (robot i sees row i of the inputs, nothing else).
The oracle instead reads the whole batched environment: each episode's own physics (mass,
motors, cables, layout), target, control delay and the true state (not the robots' noisy
sensors). It bounds what decentralised control can reach on a task: the study reports every
method's arrival time as a ratio to it. ``centralised = True`` tells
:func:`cable_mj.envs.rollout.run_episodes` to call it with the :class:`~cable_mj.envs.batch.BatchEnv`.

**The plan** (made for each episode at its first control step):

1. Tensions at the target, a small LP: the balanced tensions (sum_i T_i u_i = 0, each in
   [``tension_floor``, ``tension_cap``]) that let the slowest reel arrive soonest; then, within
   5 % of that time, the ones closest to the home tension (stiff, far from a break).
2. Reel lengths there by inverse kinematics: p_i = l0 + T_i / k - |r_i - x| (ell_i = |r_i - x| + p_i).
3. The reels go along the straight line in reel space from home to those lengths, all in
   proportion, so the slowest reel sets the pace and none waits for another; where the object
   rests along the way, and the tensions there, come from the forward kinematics (Newton's
   method on the net cable force).
4. The time law along that path: as fast as every reel can go (the speed its motor reaches at
   ``voltage_margin`` x V_max against its cable's tension, from I = (V - K v) / R), with the
   object's acceleration at most omega^2 x ``ringing_m`` (a step of acceleration a leaves a
   ringing of a / omega^2, omega the object's slowest mode on its cables at the target), by the
   classic forward-backward pass over the path's speed limits.

This is time-optimal among rest-to-rest moves between balanced configurations, not for the
arrival metric: a controller that enters the 2 cm radius with its reels still moving (the
hand-written baseline, at full voltage) can arrive up to ~10 % sooner.

**The control**, every period: the state at the time the command takes effect is predicted
with the known model (the twin's kernels) from the true state through the voltages already in
the delay queue; the command is the voltage that brings each reel to its planned length at the
end of that period, found by simulating the period and correcting (a motor is a stiff velocity
source: dV = (b / g) dp / period). The plan keeps the object near its quasi-static equilibrium,
so the same law serves a 10 g object ringing at ~27 Hz and a 0.5 kg one at ~4 Hz.
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np
from scipy.optimize import linprog

from cable_mj.physics import kernels
from cable_mj.physics.params import CableParams
from cable_mj.physics.twin import TwinState, kernel_threads

#: Path samples per episode plan.
PATH_POINTS = 128


@dataclasses.dataclass
class Oracle:
    """The centralised controller (see the module docstring); call it with a BatchEnv."""

    voltage_margin: float = 1.0
    tension_floor: float = 5.0
    tension_cap: float = 85.0
    ringing_m: float = 0.001
    corrections: int = 2
    #: None: the oracle's own law, each reel to its planned length at the clock's time. A time in
    #: seconds: the law of a teacher whose command is a smooth function of the state wherever the
    #: team is (what a student can learn from, :mod:`cable_mj.methods.student`): it goes on along
    #: the plan from the plan's point nearest the reels now (behind or ahead of the clock), and
    #: brings reels off the plan's path back onto it in this time. On the plan both are the same.
    catch_up_s: float | None = None

    centralised = True
    frame = "world"
    name = "oracle"

    def __post_init__(self):
        self.times = self.reels = self.start = None

    def __call__(self, env) -> np.ndarray:
        """(B, N) voltages for every row of ``env`` (a :class:`~cable_mj.envs.batch.BatchEnv`)."""
        new = env.steps == 0
        if self.times is None or len(self.times) != env.batch:
            new[:] = True
            self.times = np.zeros((env.batch, PATH_POINTS + 1))
            self.reels = np.zeros((env.batch, PATH_POINTS + 1, env.params.n_robots))
            self.start = np.zeros(env.batch)
        if new.any():
            rows = np.flatnonzero(new)
            self.times[rows], self.reels[rows] = plan(env, rows, self)
            self.start[rows] = env.delay[rows] * env.params.control_period
        return self._command(env)

    def replan(self, env, rows: np.ndarray, start_s: float) -> None:
        """Plan ``rows`` of ``env`` again (from their home configuration, under the physics they
        have now), their plans' clock starting at ``start_s`` seconds of the episode (plus each
        row's delay). The other rows keep their plans."""
        assert self.times is not None and self.reels is not None and self.start is not None  # planned once
        self.times[rows], self.reels[rows] = plan(env, rows, self)
        self.start[rows] = start_s + env.delay[rows] * env.params.control_period

    def _command(self, env) -> np.ndarray:
        period = env.params.control_period
        predicted = predict(env, env.state(), env.committed(), env.delay)
        t_apply = (env.steps + env.delay) * period
        if self.catch_up_s is None:
            goal = self._reel_at(t_apply + period)
        else:
            nearest, t_nearest = self._nearest(predicted.reel_pos)
            step = self._reel_at(self.start + t_nearest + period) - nearest
            goal = predicted.reel_pos + step + (nearest - predicted.reel_pos) * (period / self.catch_up_s)
        return reel_law(env, predicted, goal, self.corrections)

    def _nearest(self, reel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The point of each row's plan nearest the reel lengths ``reel`` (B, N) (the plan is a
        straight line in reel space) and its time on the plan."""
        assert self.reels is not None and self.times is not None
        first, last = self.reels[:, 0], self.reels[:, -1]
        way = last - first
        length = np.einsum("bn,bn->b", way, way)
        s = np.clip(np.einsum("bn,bn->b", reel - first, way) / np.maximum(length, 1e-18), 0.0, 1.0)
        s = np.where(length > 1e-18, s, 1.0) * PATH_POINTS
        j = np.minimum(s.astype(np.int64), PATH_POINTS - 1)
        b = np.arange(len(j))
        t = self.times[b, j] + (s - j) * (self.times[b, j + 1] - self.times[b, j])
        return first + (s / PATH_POINTS)[:, None] * way, t

    def _reel_at(self, t: np.ndarray) -> np.ndarray:
        """(B, N) planned reel lengths at times ``t`` (B,) (held before the start and after the end)."""
        assert self.times is not None and self.reels is not None and self.start is not None  # planned once
        out = np.empty((len(self.times), self.reels.shape[2]))
        kernels.plan_point(self.times, self.reels, self.start, np.asarray(t, dtype=np.float64), out)
        return out


def oracle_policy(params: CableParams | None = None) -> Oracle:
    """The oracle with its default settings (it reads each episode's physics from the environment)."""
    return Oracle()


# -- the model the oracle knows -------------------------------------------------------------------


def predict(env, state: TwinState, volts: np.ndarray, periods: np.ndarray) -> TwinState:
    """A copy of ``state`` advanced with the twin under each row's own physics: row b runs
    ``periods[b]`` control periods, period j at ``volts[j, b]`` (D, B, N)."""
    r, p = env.rows, env.params
    columns = x, y, vx, vy, reel, speed = _columns(state)
    queue = np.ascontiguousarray(volts.transpose(0, 2, 1))
    with kernel_threads(len(x)):
        kernels.predict(  # type: ignore[call-arg]
            r.constants, r.rx, r.ry, r.intact, *columns, queue, periods.astype(np.int64), p.substeps
        )
    return TwinState(
        np.stack([x, y], axis=1), np.stack([vx, vy], axis=1), reel.T.copy(), speed.T.copy(), state.broken.copy()
    )


def reel_law(env, state: TwinState, goal: np.ndarray, corrections: int) -> np.ndarray:
    """(B, N) the oracle's command from ``state``, the state it takes effect in, to the reel
    lengths ``goal`` (B, N) one period later (:func:`cable_mj.physics.kernels.reel_law`)."""
    r, p = env.rows, env.params
    columns = _columns(state)
    volts = np.empty_like(columns[4])
    with kernel_threads(len(state.obj_pos)):
        kernels.reel_law(  # type: ignore[call-arg]
            r.constants, r.rx, r.ry, r.intact, *columns, goal.T.copy(), p.control_period, corrections, p.substeps, volts
        )
    return volts.T


def _columns(state: TwinState) -> tuple[np.ndarray, ...]:
    """Contiguous copies of ``state`` in the kernels' layout: x, y, vx, vy (B,), reels, speeds (N, B).
    Copies always: for one row ``np.ascontiguousarray`` hands back views, which the kernels would
    write through into ``state``."""
    x, y = (state.obj_pos[:, k].copy() for k in (0, 1))
    vx, vy = (state.obj_vel[:, k].copy() for k in (0, 1))
    return x, y, vx, vy, state.reel_pos.T.copy(), state.reel_vel.T.copy()


# -- the plan -------------------------------------------------------------------------------------


def plan(env, rows: np.ndarray, oracle: Oracle) -> tuple[np.ndarray, np.ndarray]:
    """Times (R, M + 1) and reel lengths (R, M + 1, N) along each row's path (module docstring)."""
    c = env.rows.constants[:, rows]
    robots, home, target = env.rows.robots[rows], env.rows.home_obj[rows], env.targets[rows]
    k, l0 = c[kernels.K], c[kernels.L0]
    start_reel = env.rows.home_reel[rows]
    dist0 = np.linalg.norm(robots - home[:, None], axis=-1)
    offset = robots - target[:, None]
    dist1 = np.linalg.norm(offset, axis=-1)
    unit1 = offset / dist1[..., None]
    t_home = k * (np.array([env.rows.params[b].initial_cable_length for b in rows]) - l0)
    drive = oracle.voltage_margin * c[kernels.GAIN] * c[kernels.V_MAX]
    t_goal = np.array(
        [_goal_tensions(unit1[i], dist1[i] - dist0[i], t_home[i], c[:, i], drive[i], oracle) for i in range(len(rows))]
    )
    goal_reel = l0[:, None] + t_goal / k[:, None] - dist1
    s = np.linspace(0.0, 1.0, PATH_POINTS + 1)
    reels = start_reel[:, None] + s[None, :, None] * (goal_reel - start_reel)[:, None]
    path, tension = _equilibria(robots, reels, home, k, l0)
    # reel speed limits per path segment, as a limit on ds/dt
    slope = np.diff(reels, axis=1) * PATH_POINTS  # dp/ds
    pull = np.maximum(tension[:, 1:], tension[:, :-1])
    speed = (
        np.where(slope > 0, drive[:, None, None] - pull, drive[:, None, None] + pull) / c[kernels.BEMF][:, None, None]
    )
    limit = np.min(np.maximum(speed, 1e-6) / np.maximum(np.abs(slope), 1e-12), axis=2)
    omega2 = _slowest_mode(unit1, dist1, t_goal, k) / c[kernels.MASS]
    stretch = np.max(np.linalg.norm(np.diff(path, axis=1), axis=-1), axis=1) * PATH_POINTS  # |dx/ds|
    accel = omega2 * oracle.ringing_m / np.maximum(stretch, 1e-9)  # ds/dt^2
    return _time_law(limit, accel), reels


def _equilibria(robots, reels, home, k, l0, iterations: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Where the object rests (R, M + 1, 2) and the tensions (R, M + 1, N) for each set of reel
    lengths along the path: Newton's method on the net cable force, from the previous point."""
    rows, points, n = reels.shape
    path, tension = np.empty((rows, points, 2)), np.empty((rows, points, n))
    x = home.copy()
    for j in range(points):
        for _ in range(iterations):
            offset = robots - x[:, None]
            dist = np.linalg.norm(offset, axis=-1)
            unit = offset / dist[..., None]
            t = k[:, None] * np.maximum(dist + reels[:, j] - l0[:, None], 0.0)
            force = np.einsum("rn,rni->ri", t, unit)
            along = np.einsum("rni,rnj->rnij", unit, unit)
            stiff = (
                k[:, None, None, None] * along * (t > 0)[..., None, None]
                + (t / dist)[..., None, None] * (np.eye(2) - along)
            ).sum(1)
            x = x + np.linalg.solve(stiff, force[..., None])[..., 0]
        path[:, j], tension[:, j] = (
            x,
            k[:, None] * np.maximum(np.linalg.norm(robots - x[:, None], axis=-1) + reels[:, j] - l0[:, None], 0.0),
        )
    return path, tension


#: The goal tensions already solved, by the exact bytes of the LPs' inputs (least recently used
#: dropped past the size): the bound's N minds brief the same episode alike, and the same test
#: episode is planned by the oracle and the bound, cell after cell. HiGHS is deterministic, so a
#: hit is the answer to the bit, and two LPs (~1.7 ms, mostly scipy's checks) are saved.
_SOLVED: collections.OrderedDict[bytes, np.ndarray] = collections.OrderedDict()
SOLVED_SIZE = 1 << 16


def _goal_tensions(unit, reach_change, t_home, c, drive, oracle: Oracle) -> np.ndarray:
    """:func:`_solve_goal_tensions`, each distinct question once (:data:`_SOLVED`)."""
    numbers = (
        unit,
        reach_change,
        t_home,
        c[kernels.K],
        c[kernels.BEMF],
        drive,
        oracle.tension_floor,
        oracle.tension_cap,
    )
    key = np.concatenate([np.ravel(np.asarray(x, dtype=np.float64)) for x in numbers]).tobytes()
    if key in _SOLVED:
        _SOLVED.move_to_end(key)
    else:
        _SOLVED[key] = _solve_goal_tensions(unit, reach_change, t_home, c, drive, oracle)
        if len(_SOLVED) > SOLVED_SIZE:
            _SOLVED.popitem(last=False)
    return _SOLVED[key].copy()


def _solve_goal_tensions(unit, reach_change, t_home, c, drive, oracle: Oracle) -> np.ndarray:
    """Balanced tensions at the target (N,) with the soonest slowest reel, then closest to home."""
    n, k, bemf = len(unit), c[kernels.K], c[kernels.BEMF]
    v_in, v_out = (drive - t_home) / bemf, (drive + t_home) / bemf
    # variables [T (N), tau]; reel travel T_i / k - T_home / k - reach_change_i within tau at its speed
    a_ub = np.r_[np.c_[np.eye(n) / k, -v_in * np.ones(n)], np.c_[-np.eye(n) / k, -v_out * np.ones(n)]]
    b_ub = np.r_[t_home / k + reach_change, -t_home / k - reach_change]
    a_eq, bounds = np.c_[unit.T, np.zeros(2)], [(oracle.tension_floor, oracle.tension_cap)] * n
    fastest = linprog(
        np.r_[np.zeros(n), 1.0], A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=np.zeros(2), bounds=bounds + [(0.0, None)]
    )
    if not fastest.success:
        return _balanced(unit[None, None], np.full((1, 1, n), t_home), oracle.tension_floor, oracle.tension_cap)[0, 0]
    tau = 1.05 * fastest.x[-1] + 1e-3
    # variables [T (N), e (N)], e_i >= |T_i - T_home|, travel within tau
    eye, zero = np.eye(n), np.zeros((2 * n, n))
    closest = linprog(
        np.r_[np.zeros(n), np.ones(n)],
        A_ub=np.r_[np.c_[a_ub[:, :n], zero], np.c_[eye, -eye], np.c_[-eye, -eye]],
        b_ub=np.r_[b_ub + tau * np.r_[np.full(n, v_in), np.full(n, v_out)], np.full(n, t_home), np.full(n, -t_home)],
        A_eq=np.c_[unit.T, np.zeros((2, n))],
        b_eq=np.zeros(2),
        bounds=bounds + [(0.0, None)] * n,
    )
    return closest.x[:n] if closest.success else fastest.x[:n]


def _balanced(unit: np.ndarray, wanted: np.ndarray, floor: float, cap: float) -> np.ndarray:
    """Tensions (..., N) closest to ``wanted`` with zero net force on the object (unit (..., N, 2)
    pointing to the robots), none below ``floor`` (active set), then scaled under ``cap``."""
    u = np.swapaxes(unit, -1, -2)  # (..., 2, N)
    tension, free = wanted.copy(), np.ones(wanted.shape, dtype=bool)
    for _ in range(wanted.shape[-1]):
        uf = u * free[..., None, :]
        net = np.einsum("...kn,...n->...k", u, tension)
        gram = uf @ np.swapaxes(uf, -1, -2) + 1e-12 * np.eye(2)
        lam = np.linalg.solve(gram, net[..., None])[..., 0]
        tension = tension - np.einsum("...kn,...k->...n", uf, lam)
        low = free & (tension < floor)
        if not low.any():
            break
        tension = np.where(low, floor, tension)
        free &= ~low
    return tension * np.minimum(1.0, cap / tension.max(axis=-1, keepdims=True))


def _slowest_mode(unit, dist, tension, k) -> np.ndarray:
    """Smallest eigenvalue (R,) of the object's stiffness on taut cables, N/m: each cable adds
    k u u^T along itself and T / d (I - u u^T) across."""
    along = np.einsum("rni,rnj->rnij", unit, unit)
    taut = (tension > 0)[..., None, None]
    stiffness = (k[:, None, None, None] * along * taut + (tension / dist)[..., None, None] * (np.eye(2) - along)).sum(1)
    return np.linalg.eigvalsh(stiffness)[:, 0]


def _time_law(limit: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Times (R, M + 1) at the path points: path speed at most ``limit`` (R, M) on each segment,
    acceleration at most ``accel`` (R,), at rest at both ends (forward-backward pass)."""
    rows, m = limit.shape
    ds = 1.0 / m
    node = np.zeros((rows, m + 1))
    node[:, 1:-1] = np.minimum(limit[:, 1:], limit[:, :-1])
    for j in range(1, m + 1):
        node[:, j] = np.minimum(node[:, j], np.sqrt(node[:, j - 1] ** 2 + 2.0 * accel * ds))
    for j in range(m - 1, -1, -1):
        node[:, j] = np.minimum(node[:, j], np.sqrt(node[:, j + 1] ** 2 + 2.0 * accel * ds))
    dt = 2.0 * ds / np.maximum(node[:, 1:] + node[:, :-1], 1e-12)
    return np.concatenate([np.zeros((rows, 1)), np.cumsum(dt, axis=1)], axis=1)
