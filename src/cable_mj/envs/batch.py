"""One batched environment under every closed loop of the project (the VMAS shape).

:class:`BatchEnv` runs B episodes side by side: ``reset(targets, ...)`` puts any subset of them
at home, ``step(volts)`` holds each row's N voltages for one control period and returns what
every loop needs: the robots' inputs, the team reward, which episodes ended, and why. The
evaluator (:func:`cable_mj.envs.rollout.run_episodes`), Q-learning, the GA, video recording and the
Gymnasium / multi-agent interfaces all step this class, so there is one reward, one scorer and
one recorder.

Per control period, for every running row: the command is clipped to the motor range, delayed
by the row's control delay (the motor holds the home voltage until the first command arrives),
dead motors get 0 V, then the backend advances ``substeps`` physics steps and scores each.
Mid-episode perturbations (:mod:`cable_mj.envs.perturbations`, ``reset(faults=)``) strike at the
start of the period they name: a motor from then on at 0 V, a cable that pulls no more (the
twin only), an impulse or a mass landing on the object (mass: the twin only), a robot whose
inputs hold their last value. ``recovery_s`` is the time from the first one to the start of
the final stretch within the arrival radius (inf: never back for good; NaN: no perturbation).

Scoring, per physics step j (t_j = j h, dist_j the object-target distance after step j):
cost = sum_j dist_j h up to t_end + 50 (T - t_end) (Eqn 2); t_end is T, or the step after which
a cable first exceeded its break length (the episode stops there); arrival = first t_j within
the arrival radius; success = not broken and within the radius for every t_j in [T - hold, T];
settling = start of the final stretch within the radius; sse = dist at t_end. Step 0 (the
start) counts for arrival and settling, not for the cost. Effort: electrical energy sum V I h
from the motor model (I = (V - K v) / R, K and R from the stall force and no-load speed), mean
|dV| between consecutive control periods (the first from the home hold voltage), and the
voltage ripple: the RMS deviation of each motor's voltage from its own mean over the last
``hold_s`` (averaged over motors; NaN for an episode that broke). Tracking, from
``track_from_s`` on: RMS and max distance and the fraction of steps within the radius.

Rows are independent: each may have its own robot layout and physics (any
:class:`~cable_mj.physics.params.CableParams` that shares the team size and the time base), target,
dead motors and delay; rows may be reset at any time (``mask=``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cable_mj.envs.observations import (
    PROPRIO_SEED,
    add_sensor_noise,
    check_frames,
    check_observations,
    proprio_inputs,
)
from cable_mj.envs.perturbations import NEVER, Faults
from cable_mj.envs.policy import Briefing
from cable_mj.envs.target_sets import check_targets
from cable_mj.envs.tasks import MAX_DELAY
from cable_mj.errors import CableMJError
from cable_mj.physics import kernels
from cable_mj.physics.backends import BACKENDS, Rows
from cable_mj.physics.params import CableParams
from cable_mj.physics.twin import TwinState, cable_lengths, check_volts, pack_constants

#: Eqn 2's weight on the time an episode lost to a broken cable, per second.
BREAK_PENALTY = 50.0
#: Largest memory a batch may take (its state, command queue, accumulators and, when recording,
#: the trajectories): a typo in a batch size is an error, not an exhausted machine.
MAX_BATCH_BYTES = 4 * 2**30
#: What a row's physics may not change: the team and the time base every row shares.
SHARED_FIELDS = (
    "n_robots",
    "timestep",
    "control_period",
    "episode_s",
    "arrival_radius",
    "hold_s",
    "rho_scale",
    "phi_scale",
    "velocity_scale",
)


def progress_reward(dist_before: np.ndarray, dist_after: np.ndarray) -> np.ndarray:
    """Eqn 3: R_t = |r_BT(t)| - |r_BT(t+1)|, the distance the object gained on its target."""
    return dist_before - dist_after


@dataclasses.dataclass
class Episodes:
    """One entry per episode, numpy arrays of shape (B,); ``trajectories`` only when recorded."""

    cost: np.ndarray
    t_end: np.ndarray
    broken: np.ndarray
    arrived: np.ndarray
    arrival_time: np.ndarray
    success: np.ndarray
    settling_time: np.ndarray
    sse: np.ndarray
    energy_j: np.ndarray
    mean_abs_dv: np.ndarray
    ripple_v: np.ndarray
    rms_error: np.ndarray
    max_error: np.ndarray
    inside_fraction: np.ndarray
    recovery_s: np.ndarray | None = None
    trajectories: dict | None = None


class BatchEnv:
    """B episodes of one team, batch first; see the module docstring.

    ``frame`` is the velocity frame of the robots' inputs ("world" or "robot"; or one per robot,
    (N,), or one per robot and episode, (B, N): a mixed team); ``observations`` the observation
    set (:data:`cable_mj.envs.observations.OBSERVATION_SETS`: "paper", or "proprio" with each
    robot's own reel and motor current); ``record`` keeps a
    control-rate trajectory of every row (``episodes().trajectories``); the tracking metrics
    count physics steps from ``track_from_s`` on."""

    def __init__(
        self,
        params: CableParams,
        batch: int,
        *,
        backend: str = "twin",
        frame: str = "world",
        threads: int | None = None,
        record: bool = False,
        track_from_s: float = 0.0,
        observations: str = "paper",
    ):
        check_observations(observations)
        if backend not in BACKENDS:
            raise CableMJError(f"unknown backend {backend!r}; expected one of {tuple(BACKENDS)}")
        if not isinstance(batch, (int, np.integer)) or isinstance(batch, bool) or batch < 1:
            raise CableMJError(f"batch must be a positive integer, got {batch!r}")
        if threads is not None and (not isinstance(threads, (int, np.integer)) or threads < 1):
            raise CableMJError(f"threads must be a positive integer, got {threads!r}")
        needed = batch_bytes(params, int(batch), record)
        if needed > MAX_BATCH_BYTES:
            raise CableMJError(
                f"a batch of {batch} episodes of {params.n_robots} robots{' recorded' if record else ''} "
                f"needs ~{needed / 2**30:.1f} GiB; at most {MAX_BATCH_BYTES / 2**30:.0f} GiB"
            )
        self.params, self.batch, self.frame, self.observations = params, int(batch), frame, observations
        n, b = params.n_robots, self.batch
        self.robot_frame = check_frames(frame, (b, n))  # (B, N): which inputs are in the robot's frame
        self._frames = [f for f in (False, True) if (self.robot_frame == f).any()]  # both: a mixed team
        self.started = False  # every row has been reset at least once (stepping before that is an error)
        self._reset_once = np.zeros(b, dtype=bool)
        self.rows = Rows.empty(params, b)
        self._set_params(np.arange(b), [params] * b)
        self.rows.track_from[:] = int(round(track_from_s / params.timestep))
        self.backend = BACKENDS[backend](self.rows, threads)
        self.faults = Faults.none(b, n)  # the dead motors too: off from period 0
        self._strikes = self._freezes = False  # some row has a push, payload or snap / a sensor dropout
        self.held: np.ndarray | None = None  # the inputs last handed out, while a robot's sensors may freeze
        self.delay = np.zeros(b, dtype=np.int64)
        self.noise = np.zeros(b)  # sensor noise: standard deviation on each scaled input
        self.paths: np.ndarray | None = None  # moving targets: (B, K + 1, 2) per control time
        self.moving = np.zeros(b, dtype=bool)
        self.queue = np.zeros((MAX_DELAY + 1, b, n))  # commands by period k mod (MAX_DELAY + 1)
        self.acc = np.zeros((kernels.N_ACCUMULATORS, b))
        self.live = np.zeros(b, dtype=bool)  # running in the physics (reset, not broken, not timed out)
        self.steps = np.zeros(b, dtype=np.int64)  # control periods done in the current episode
        self.applied = np.zeros((n, b))  # the voltage in effect now, (N, B) as the kernels read it
        self.abs_dv = np.zeros(b)
        self.ripple_ref, self.ripple_sum, self.ripple_sq = np.zeros((b, n)), np.zeros((b, n)), np.zeros((b, n))
        self.rng = np.random.default_rng()
        self.proprio_rng = np.random.default_rng(PROPRIO_SEED)  # always seeded: see observations.PROPRIO_SEED
        self.recorder = _Recorder(params, b) if record else None
        self.window_from = params.n_control_steps - round(params.hold_s / params.control_period)  # the ripple's

    # -- episode setup ---------------------------------------------------------------------------
    def _set_params(self, rows: np.ndarray, row_params: list) -> None:
        r = self.rows
        groups: dict[int, list] = {}
        for b, p in zip(rows, row_params):
            r.params[b] = p
            groups.setdefault(id(p), [p, []])[1].append(b)
        for p, sel in groups.values():
            r.constants[:, sel] = pack_constants(p)[:, None]
            r.robots[sel], r.home_obj[sel], r.home_reel[sel] = p.robots, p.home_object_position, p.home_reel_lengths
            r.hold[sel] = p.hold_voltage
        r.rx[:, rows], r.ry[:, rows] = r.robots[rows, :, 0].T, r.robots[rows, :, 1].T

    def _rows_arg(self, name: str, value, rows: np.ndarray, shape: tuple, dtype) -> np.ndarray | None:
        """A per-row argument given for the whole batch (B, ...) or for the reset rows only."""
        if value is None:
            return None
        arr = np.asarray(value, dtype=dtype)
        if arr.shape == (self.batch,) + shape:
            return arr[rows]
        if arr.shape == (len(rows),) + shape:
            return arr
        raise CableMJError(
            f"{name} must have shape ({self.batch}, {', '.join(map(str, shape))}) or one row per "
            f"reset episode, got {arr.shape}"
        )

    def _row_params(self, rows: np.ndarray, layouts, physics) -> list:
        """The system each reset row runs: explicit ``physics`` rows, ``layouts`` on the env's params, or the env's."""
        if physics is not None and layouts is not None:
            raise CableMJError("give per-episode layouts or per-episode physics, not both")
        if layouts is not None:
            layouts = self._rows_arg("layouts", layouts, rows, (self.params.n_robots, 2), float)
            unique, index = np.unique(layouts.reshape(len(rows), -1), axis=0, return_inverse=True)
            distinct = [self.params.replace(robot_positions=tuple(map(tuple, u.reshape(-1, 2)))) for u in unique]
            return [distinct[i] for i in index.reshape(-1)]
        if physics is None:
            return [self.params] * len(rows)
        physics = list(physics)
        if len(physics) not in (self.batch, len(rows)):
            raise CableMJError(
                f"physics must list one CableParams per episode ({self.batch} or {len(rows)}), got {len(physics)}"
            )
        if len(physics) == self.batch:
            physics = [physics[b] for b in rows]
        for p in {id(p): p for p in physics}.values():
            if not isinstance(p, CableParams):
                raise CableMJError(f"physics rows must be CableParams, got {type(p).__name__}")
            differ = [f for f in SHARED_FIELDS if getattr(p, f) != getattr(self.params, f)]
            if differ:
                raise CableMJError(f"an episode's physics may not change {', '.join(differ)} (shared by the batch)")
        return physics

    def reset(
        self,
        targets=None,
        *,
        paths=None,
        layouts=None,
        physics=None,
        dead=None,
        delay=None,
        noise=None,
        faults: Faults | None = None,
        seed=None,
        mask=None,
    ) -> np.ndarray:
        """Start new episodes at home in the rows of ``mask`` (default: all) and return every
        row's inputs (B, N, 4). Per-row arguments have B rows or one per reset row: ``targets``
        (., 2), or ``paths`` (., K + 1, 2) for a moving target: its position at each control time
        t_k, held over the period from t_k (the reward of a period is the progress toward the
        target held in it); ``layouts`` (., N, 2) robot positions or ``physics`` (a CableParams per row);
        ``dead`` (., N) motors held at 0 V; ``delay`` (.,) control periods; ``noise`` (.,) or one
        number: the standard deviation of Gaussian sensor noise on each scaled input, drawn
        independently per robot and period; ``faults`` a :class:`~cable_mj.envs.perturbations.Faults`
        (B or one row per reset episode): the mid-episode perturbations. ``seed`` reseeds the noise."""
        rows = np.arange(self.batch) if mask is None else np.flatnonzero(self._mask(mask))
        check_seed(seed)
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.proprio_rng = np.random.default_rng([PROPRIO_SEED, seed])
        if len(rows) == 0:
            return self.observe()
        k_end = self.params.n_control_steps
        paths = self._rows_arg("paths", paths, rows, (k_end + 1, 2), float)
        if (paths is None) == (targets is None):
            raise CableMJError("reset needs a target or a target path per episode (one of the two)")
        targets = paths[:, 0] if paths is not None else self._rows_arg("targets", targets, rows, (2,), float)
        row_params = self._row_params(rows, layouts, physics)
        if paths is None:
            _check_workspace(row_params, targets, rows)
        else:
            _check_workspace(
                [p for p in row_params for _ in range(k_end + 1)], paths.reshape(-1, 2), np.repeat(rows, k_end + 1)
            )
            if self.paths is None:
                self.paths = np.zeros((self.batch, k_end + 1, 2))
            self.paths[rows] = paths
        self.moving[rows] = paths is not None
        dead = self._rows_arg("dead", dead, rows, (self.params.n_robots,), None)
        if dead is not None and dead.dtype != bool:
            raise CableMJError(f"dead must be a boolean array, got {dead.dtype}")
        delay = self._rows_arg("delay", delay, rows, (), None)
        if delay is not None and (delay.dtype.kind not in "iu" or delay.min() < 0 or delay.max() > MAX_DELAY):
            raise CableMJError(f"delay must be whole control periods in 0..{MAX_DELAY}, got {delay!r}")
        noise = self._rows_arg("noise", np.broadcast_to(0.0 if noise is None else noise, len(rows)), rows, (), float)
        if not np.all(np.isfinite(noise) & (noise >= 0)):
            raise CableMJError("sensor noise must be a finite standard deviation >= 0")
        faults = self._faults_arg(faults, rows)
        self._set_params(rows, row_params)
        self.noise[rows] = noise
        self.rows.tx[rows], self.rows.ty[rows] = targets[:, 0], targets[:, 1]
        if dead is not None:
            faults.motor_off[dead] = 0
        self.faults.put(rows, faults)
        f = self.faults
        self._strikes = bool((f.push_at < NEVER).any() or (f.payload_at < NEVER).any() or (f.snap < NEVER).any())
        self._freezes = bool((f.freeze_from < NEVER).any())
        self.delay[rows] = 0 if delay is None else delay
        self.backend.reset_rows(rows)
        start = np.linalg.norm(self.rows.home_obj[rows] - targets, axis=1)
        acc = self.acc
        acc[:, rows] = 0.0
        acc[kernels.END, rows] = -1.0
        inside = start <= self.params.arrival_radius  # a target within the radius of home counts as reached
        acc[kernels.ARRIVE, rows] = acc[kernels.SETTLE, rows] = np.where(inside, 0.0, -1.0)
        acc[kernels.DIST, rows] = start
        self.live[rows], self.steps[rows] = True, 0
        if not self.started:
            self._reset_once[rows] = True
            self.started = bool(self._reset_once.all())
        self.applied[:, rows] = self.rows.hold[rows]
        self.abs_dv[rows] = 0.0
        self.ripple_sum[rows] = self.ripple_sq[rows] = 0.0
        if self.recorder:
            self.recorder.start(rows, targets)
        return self.observe()

    def _faults_arg(self, faults: Faults | None, rows: np.ndarray) -> Faults:
        """The reset rows' perturbations (a copy): ``faults`` given for the batch or for those rows."""
        if faults is None:
            return Faults.none(len(rows), self.params.n_robots)
        if not isinstance(faults, Faults):
            raise CableMJError(f"faults must be a cable_mj.envs.perturbations.Faults, got {type(faults).__name__}")
        faults.check(self.params.n_robots)
        if faults.batch not in (self.batch, len(rows)):
            raise CableMJError(
                f"faults must have {self.batch} rows or one per reset episode ({len(rows)}), got {faults.batch}"
            )
        faults = faults.take(rows if faults.batch == self.batch else np.arange(len(rows)))  # a copy: dead is added
        unsupported = faults.mujoco_unsupported if self.backend.name != "twin" else []
        if (faults.push_at < NEVER).any() and not hasattr(self.backend, "kick"):
            unsupported.append("push")
        if unsupported:
            raise CableMJError(
                f"backend {self.backend.name!r} does not model a {' or '.join(unsupported)}; run it on --backend twin"
            )
        return faults

    def _strike(self) -> None:
        """The perturbations that strike at the start of this period, in the running rows."""
        f, live, k = self.faults, self.live, self.steps
        pushed = np.flatnonzero(live & (f.push_at == k))
        landed = np.flatnonzero(live & (f.payload_at == k))
        if len(pushed):
            mass = self.rows.constants[kernels.MASS, pushed]
            self.backend.kick(pushed, f.impulse[pushed] / mass[:, None], np.ones(len(pushed)))
        if len(landed):
            mass = self.rows.constants[kernels.MASS, landed]
            for b in landed:  # once per episode: the twin's constants of the heavier object
                self.rows.constants[:, b] = pack_constants(
                    self.rows.params[b].replace(mass=self.rows.params[b].mass + f.payload_kg[b])
                )
            self.backend.kick(landed, np.zeros((len(landed), 2)), mass / self.rows.constants[kernels.MASS, landed])
        if (f.snap < NEVER).any():
            self.rows.intact[:] = f.snap.T > k

    def _mask(self, mask) -> np.ndarray:
        mask = np.asarray(mask)
        if mask.shape != (self.batch,) or mask.dtype != bool:
            raise CableMJError(f"mask must be a boolean array of shape ({self.batch},), got {mask.dtype} {mask.shape}")
        return mask

    def retarget(self, targets, mask=None) -> None:
        """Move the targets of running rows (a moving target: it holds for the next control
        period); each must lie in its row's workspace."""
        rows = np.arange(self.batch) if mask is None else np.flatnonzero(self._mask(mask))
        targets = self._rows_arg("targets", targets, rows, (2,), float)
        _check_workspace([self.rows.params[b] for b in rows], targets, rows)
        self._retarget(targets, rows)

    def _retarget(self, targets: np.ndarray, rows: np.ndarray) -> None:
        """Move the targets of ``rows`` (checked already: a moving target's path, at reset)."""
        self.rows.tx[rows], self.rows.ty[rows] = targets[:, 0], targets[:, 1]
        state = self.backend.state()
        self.acc[kernels.DIST, rows] = np.linalg.norm(state.obj_pos[rows] - targets, axis=1)

    # -- stepping --------------------------------------------------------------------------------
    def step(self, volts) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Hold ``volts`` (B, N) for one control period. Returns inputs (B, N, 4), reward (B,)
        (Eqn 3 for rows that ran, 0 otherwise), done (B,) (the episode ended in this period) and
        info: "broken" and "time_limit" (B,) say why, "inside" (B,) is the share of the period's
        physics steps within the arrival radius (counted from ``track_from_s``; a step after a
        break is outside)."""
        p = self.params
        if not self.started:
            raise CableMJError("step before reset: reset every episode of the batch first")
        command = check_volts(volts, (self.batch, p.n_robots))
        ran = self.live.copy()
        if self._strikes:
            self._strike()
        kernels.command(
            0,
            self.batch,
            command,
            self.rows.constants[kernels.V_MAX],
            self.faults.motor_off,
            self.delay,
            self.queue,
            self.steps,
            self.live,
            self.rows.hold,
            self.window_from,
            self.applied,
            self.abs_dv,
            self.ripple_ref,
            self.ripple_sum,
            self.ripple_sq,
        )
        if self.recorder:
            self.recorder.sample(ran, self.steps, self.backend.state(), self.rows, self.applied.T)
        before, inside_before = self.acc[kernels.DIST].copy(), self.acc[kernels.IN_AFTER].copy()
        self.backend.advance(
            self.applied, self.live, self.steps * p.substeps + 1, p.substeps, p.arrival_radius, self.acc
        )
        self.steps += ran
        reward = np.where(ran, progress_reward(before, self.acc[kernels.DIST]), 0.0)  # before a moving target moves on
        broken = ran & ~self.live
        time_limit = self.live & (self.steps >= p.n_control_steps)
        self.live &= ~time_limit
        done = broken | time_limit
        moving = self.moving & self.live
        if moving.any() and self.paths is not None:
            rows = np.flatnonzero(moving)
            self._retarget(self.paths[rows, self.steps[rows]], rows)
        if self.recorder and done.any():
            self.recorder.finish(done, self.steps, self.backend.state(), self.rows, self.applied.T)
        inside = (self.acc[kernels.IN_AFTER] - inside_before) / p.substeps
        return self.observe(), reward, done, {"broken": broken, "time_limit": time_limit, "inside": inside}

    @property
    def compilable(self) -> bool:
        """Whether :meth:`kernel_view` serves these episodes (see there)."""
        return not (
            self.backend.name != "twin"
            or len(self._frames) != 1
            or self.observations != "paper"
            or self.recorder
            or self.moving.any()
            or self._strikes
            or self._freezes
        )

    def noise_draws(self, periods: int) -> np.ndarray:
        """The standard normal draws (periods, B, N, 4) the sensor noise of the next ``periods``
        steps takes from :attr:`rng`, in the order :meth:`step` would take them; (periods, 0, N, 4)
        when no row has noise, as step draws nothing then."""
        shape = (periods, self.batch if self.noise.any() else 0, self.params.n_robots, 4)
        return self.rng.normal(size=shape) if shape[1] else np.zeros(shape)

    def kernel_view(self) -> tuple:
        """The arrays and settings :func:`kernels.period` steps in place, for a loop that runs
        many periods inside one compiled call (Q-learning's): valid until the next reset. Only
        what that kernel does: the twin, one velocity frame, the paper's inputs, no recorder,
        no moving target and no mid-episode fault (the loop draws the sensor noise, the kernel adds it)."""
        p, r, s, f = self.params, self.rows, self.backend, self.faults
        if not self.compilable:
            raise CableMJError("a compiled loop runs the twin with one frame, paper inputs and no recorder or faults")
        home_x, home_y = np.ascontiguousarray(r.home_obj[:, 0]), np.ascontiguousarray(r.home_obj[:, 1])
        system = (r.constants, r.rx, r.ry, r.tx, r.ty, home_x, home_y, r.intact, r.track_from, r.hold)
        state = (s.x, s.y, s.vx, s.vy, s.p, s.v, s.dx, s.dy, s.reach)
        control = (
            f.motor_off,
            self.delay,
            self.queue,
            self.steps,
            self.live,
            self.applied,
            self.abs_dv,
            self.ripple_ref,
            self.ripple_sum,
            self.ripple_sq,
            self.acc,
        )
        settings = (
            self.window_from,
            p.n_control_steps,
            p.substeps,
            p.arrival_radius,
            self._frames[0],
            p.rho_scale,
            p.velocity_scale,
            p.phi_scale,
        )
        return system, state, control, settings

    # -- what the loops read ---------------------------------------------------------------------
    def state(self) -> TwinState:
        """The physics state of every row (a copy); ``broken`` marks rows whose cable broke."""
        state = self.backend.state()
        state.broken = self.acc[kernels.END] >= 0
        return state

    @property
    def targets(self) -> np.ndarray:
        return np.stack([self.rows.tx, self.rows.ty], axis=1)

    @property
    def running(self) -> np.ndarray:
        """(B,) rows whose episode is still going."""
        return self.live.copy()

    def observe(self) -> np.ndarray:
        """Every robot's scaled inputs (B, N, 4; 7 for "proprio") in the env's frame, through the sensor noise.

        The same numbers as :func:`cable_mj.envs.observations.scaled_inputs` of the state, to the bit
        (tests/test_batch.py), computed by one kernel and libm's ``atan2`` (:func:`kernels.atan2`)."""
        p, r = self.params, self.rows
        x, y, vx, vy = self.backend.object_rows()
        out, cross, dot = np.empty((self.batch, p.n_robots, 4)), np.empty(r.rx.T.shape), np.empty(r.rx.T.shape)
        frames = self._frames
        for robot_frame in frames:  # a mixed team: both frames, each robot's own kept
            both = out if len(frames) == 1 else np.empty_like(out)
            kernels.observe(
                r.rx,
                r.ry,
                x,
                y,
                vx,
                vy,
                r.tx,
                r.ty,
                np.ascontiguousarray(r.home_obj[:, 0]),
                np.ascontiguousarray(r.home_obj[:, 1]),
                robot_frame,
                p.rho_scale,
                p.velocity_scale,
                both,
                cross,
                dot,
            )
            if len(frames) > 1:
                out[self.robot_frame == robot_frame] = both[self.robot_frame == robot_frame]
        phi = kernels.atan2(cross, dot)
        phi[phi <= -np.pi] = np.pi
        out[..., 1] = np.clip(phi / p.phi_scale, -1.0, 1.0)
        if self.noise.any():
            out = add_sensor_noise(out, self.noise, self.rng)
        if self.observations == "proprio":
            out = np.concatenate([out, self._proprio()], axis=2)
        return self._freeze(out)

    def _proprio(self) -> np.ndarray:
        """(B, N, 3): :func:`~cable_mj.envs.observations.proprio_inputs` of each row's reels and motors."""
        state, c = self.backend.state(), self.rows.constants
        return proprio_inputs(
            self.params,
            state.reel_pos - self.rows.home_reel,
            state.reel_vel,
            self.applied.T,
            c[kernels.EMF_K][:, None],
            c[kernels.V_MAX][:, None],
            self.proprio_rng,
        )

    def _freeze(self, out: np.ndarray) -> np.ndarray:
        """A robot whose sensors dropped out is handed its last inputs again (sensor dropout)."""
        if not self._freezes:
            return out
        f = self.faults
        k = self.steps[:, None]
        frozen = (f.freeze_from <= k) & (k < f.freeze_to)
        if self.held is not None and frozen.any():
            out[frozen] = self.held[frozen]
        self.held = out.copy()
        return out

    def briefing(self, rows=None) -> Briefing:
        """What every robot knows before the episodes of ``rows`` (default: all) start
        (:class:`~cable_mj.envs.policy.Briefing`): each row's physics, target and delay."""
        rows = np.arange(self.batch) if rows is None else np.asarray(rows)
        return Briefing(
            self.batch,
            rows.copy(),
            [self.rows.params[b] for b in rows],
            self.targets[rows],
            self.delay[rows].copy(),
        )

    def committed(self) -> np.ndarray:
        """(D, B, N), D the longest delay: the voltages each motor will get in the next periods
        from commands already issued (the home hold voltage before the first arrives, 0 V on a
        dead motor), as :func:`kernels.command` will apply them; row b's first ``delay[b]``
        entries are meaningful. What a model-based controller predicts a delayed row with."""
        out = np.empty((int(self.delay.max(initial=0)), self.batch, self.params.n_robots))
        kernels.committed(self.queue, self.steps, self.delay, self.rows.hold, self.faults.motor_off, out)
        return out

    def central_state(self) -> np.ndarray:
        """(B, 6 + 3N) everything a centralised critic may see: object position and velocity,
        target, reel lengths and speeds, cable tensions (SI units)."""
        s = self.state()
        c = self.rows.constants
        stretch = cable_lengths(self.rows.robots, s.obj_pos, s.reel_pos) - c[kernels.L0][:, None]
        tension = c[kernels.K][:, None] * np.maximum(stretch, 0.0) * self.rows.intact.T
        return np.concatenate([s.obj_pos, s.obj_vel, self.targets, s.reel_pos, s.reel_vel, tension], axis=1)

    def episode_physics(self) -> np.ndarray:
        """(B, 5) each row's episode as drawn, what no robot may read and a critic that trains
        decentralised actors may (asymmetric actor-critic), in the columns of
        :data:`~cable_mj.envs.observations.EPISODE_PHYSICS`: the object's mass (kg), the motors'
        no-load cable speed (m/s), the cable stiffness (N/m), the control delay (periods) and the
        sensor noise (std of a scaled input)."""
        c = self.rows.constants
        noload = c[kernels.V_MAX] * c[kernels.GAIN] / c[kernels.BEMF]  # I = (V - K v) / R is 0 at v = V / K
        return np.stack([c[kernels.MASS], noload, c[kernels.K], self.delay.astype(float), self.noise], axis=1)

    def episodes(self) -> Episodes:
        """The metrics of each row's current (or last) episode; see the module docstring."""
        if not self.started:
            raise CableMJError("no episodes yet: reset every episode of the batch first")
        p, acc = self.params, self.acc
        h, n_steps = p.timestep, p.n_physics_steps
        hold_steps = int(round(p.hold_s / h))
        broken = acc[kernels.END] >= 0
        t_end = np.where(broken, acc[kernels.END], n_steps) * h
        arrived = acc[kernels.ARRIVE] >= 0
        success = ~broken & (acc[kernels.SETTLE] >= 0) & (acc[kernels.SETTLE] <= n_steps - hold_steps)
        window = round(p.hold_s / p.control_period)
        with np.errstate(invalid="ignore", divide="ignore"):
            var = np.maximum(self.ripple_sq / window - (self.ripple_sum / window) ** 2, 0.0)
            n_after = acc[kernels.N_AFTER]
            return Episodes(
                cost=acc[kernels.COST] + BREAK_PENALTY * (p.episode_s - t_end),
                t_end=t_end,
                broken=broken,
                arrived=arrived,
                arrival_time=np.where(arrived, acc[kernels.ARRIVE] * h, np.nan),
                success=success,
                settling_time=np.where(success, acc[kernels.SETTLE] * h, np.nan),
                sse=acc[kernels.DIST].copy(),
                energy_j=acc[kernels.ENERGY].copy(),
                mean_abs_dv=np.where(self.steps > 0, self.abs_dv / (np.maximum(self.steps, 1) * p.n_robots), np.nan),
                ripple_v=np.where(broken, np.nan, np.sqrt(var).mean(axis=1)),
                rms_error=np.sqrt(acc[kernels.SQ_AFTER] / n_after),
                max_error=np.where(n_after > 0, acc[kernels.MAX_AFTER], np.nan),
                inside_fraction=acc[kernels.IN_AFTER] / n_after,
                recovery_s=self._recovery(broken),
                trajectories=self.recorder.data if self.recorder else None,
            )

    def _recovery(self, broken: np.ndarray) -> np.ndarray:
        """(B,) s from each row's first perturbation to the start of its final stretch within the
        arrival radius (0 if it never left); inf if never back for good, NaN without a perturbation."""
        onset, settle = self.faults.onset, self.acc[kernels.SETTLE]
        back = ~broken & (settle >= 0)
        since = np.maximum(settle * self.params.timestep - onset * self.params.control_period, 0.0)
        return np.where(onset < NEVER, np.where(back, since, np.inf), np.nan)

    def close(self) -> None:
        self.backend.close()

    def __enter__(self) -> BatchEnv:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_seed(seed) -> None:
    """A ``reset(seed=...)``: None or a whole number >= 0 (what Gymnasium's seeding accepts)."""
    if seed is not None and (not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0):
        raise CableMJError(f"seed must be None or a whole number >= 0, got {seed!r}")


def batch_bytes(params: CableParams, batch: int, record: bool) -> int:
    """About the memory a :class:`BatchEnv` of ``batch`` rows holds (float64 throughout): per
    row, the command queue and motor state, the constants and accumulators, the inputs, and
    the control-rate trajectory when recording."""
    n = params.n_robots
    per_row = (MAX_DELAY + 1 + 16) * n + kernels.N_CONSTANTS + kernels.N_ACCUMULATORS + 32
    if record:
        per_row += (params.n_control_steps + 1) * (3 * n + 7)
    return 8 * batch * per_row


def _check_workspace(row_params: list, targets: np.ndarray, rows: np.ndarray) -> None:
    """Each target must lie inside its own system's workspace (one-line error otherwise)."""
    groups: dict[int, list] = {}
    for k, p in enumerate(row_params):
        groups.setdefault(id(p), [p, []])[1].append(k)
    for p, sel in groups.values():
        try:
            check_targets(p, targets[sel])
        except CableMJError as err:
            if len(groups) == 1:
                raise
            raise CableMJError(f"robot layout of episode {rows[sel[0]]}: {err}") from None


class _Recorder:
    """Control-rate samples k = 0..K at t_k = k * control_period of every row: the state at t_k,
    the voltage in effect from t_k and the target then ("target_path"; "target" is the first)
    (after the end: the final state and voltage, held)."""

    def __init__(self, params: CableParams, batch: int):
        n, s = params.n_robots, params.n_control_steps + 1
        self.data = {
            "time": np.arange(s) * params.control_period,
            "obj_pos": np.zeros((batch, s, 2)),
            "dist": np.zeros((batch, s)),
            "volts": np.zeros((batch, s, n)),
            "tension": np.zeros((batch, s, n)),
            "qpos": np.zeros((batch, s, 2 + n)),
            "target": np.zeros((batch, 2)),
            "target_path": np.zeros((batch, s, 2)),
        }

    def start(self, rows: np.ndarray, targets: np.ndarray) -> None:
        self.data["target"][rows] = targets

    def sample(self, rows: np.ndarray, k: np.ndarray, state: TwinState, tables: Rows, volts: np.ndarray) -> None:
        """Sample the rows of the bool mask ``rows``, each at its own period ``k``."""
        b = np.flatnonzero(rows)
        d, kb = self.data, k[b]
        c = tables.constants[:, b]
        lengths = cable_lengths(tables.robots[b], state.obj_pos[b], state.reel_pos[b])
        target = np.stack([tables.tx[b], tables.ty[b]], axis=1)
        d["obj_pos"][b, kb], d["target_path"][b, kb] = state.obj_pos[b], target
        d["dist"][b, kb] = np.linalg.norm(state.obj_pos[b] - target, axis=1)
        d["volts"][b, kb] = volts[b]
        d["tension"][b, kb] = (
            c[kernels.K][:, None] * np.maximum(lengths - c[kernels.L0][:, None], 0.0) * tables.intact[:, b].T
        )
        d["qpos"][b, kb] = np.concatenate([state.obj_pos[b], state.reel_pos[b]], axis=1)

    def finish(self, rows: np.ndarray, k: np.ndarray, state: TwinState, tables: Rows, volts: np.ndarray) -> None:
        """Ended episodes: their final state and voltage, held to the end of the record."""
        self.sample(rows, k, state, tables, volts)
        for b in np.flatnonzero(rows):
            for key in ("obj_pos", "dist", "volts", "tension", "qpos", "target_path"):
                self.data[key][b, k[b] :] = self.data[key][b, k[b]]
