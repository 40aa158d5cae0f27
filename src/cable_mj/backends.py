"""The simulators behind :class:`cable_mj.batch.BatchEnv`: each advances a batch of episodes by
one control period and scores every physics step with the same kernel.

- ``twin``: the analytic twin (:mod:`cable_mj.kernels`), structure-of-arrays state, SIMD lanes
  over episodes, chunks over threads, scoring fused into the step;
- ``mujoco``: real MuJoCo, ``mujoco.rollout`` on a persistent thread pool, one call per control
  period for the running episodes; the block of states that comes back is scored by
  ``kernels.score_block``, the twin's per-step rule;
- ``warp``: MuJoCo Warp, every row a world of one model, one captured graph per control period,
  scored the same way (:mod:`cable_mj.warp_backend`; needs the ``warp`` extra).

All read the environment's per-episode tables (:class:`Rows`) and report the current state as
a :class:`~cable_mj.twin.TwinState`. Rows of episodes that are not running are left untouched.
"""

from __future__ import annotations

import dataclasses
import os

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from cable_mj import kernels
from cable_mj.model import build_model
from cable_mj.params import CableParams
from cable_mj.twin import TwinState, kernel_threads


@dataclasses.dataclass
class Rows:
    """Per-episode tables the environment keeps and the backends read (all batch-last for the
    kernels, except the batch-first copies used by observations)."""

    params: list                 # CableParams per row (rows sharing a system share the object)
    constants: np.ndarray        # (NC, B)
    rx: np.ndarray               # (N, B) robot x
    ry: np.ndarray               # (N, B) robot y
    robots: np.ndarray           # (B, N, 2)
    home_obj: np.ndarray         # (B, 2)
    home_reel: np.ndarray        # (B, N)
    hold: np.ndarray             # (B,) the voltage that holds the home tension
    tx: np.ndarray               # (B,) target x
    ty: np.ndarray               # (B,) target y
    track_from: np.ndarray       # (B,) first physics step counted by the tracking metrics
    intact: np.ndarray           # (N, B) 1.0 per cable, 0.0 once it snapped (a fault; the twin only)

    @classmethod
    def empty(cls, params: CableParams, batch: int) -> "Rows":
        n = params.n_robots
        return cls([params] * batch, np.zeros((kernels.N_CONSTANTS, batch)), np.zeros((n, batch)),
                   np.zeros((n, batch)), np.zeros((batch, n, 2)), np.zeros((batch, 2)), np.zeros((batch, n)),
                   np.zeros(batch), np.zeros(batch), np.zeros(batch), np.zeros(batch, dtype=np.int64), np.ones((n, batch)))


def score_period(rows: Rows, run: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, volts: np.ndarray,
                 live: np.ndarray, step0: np.ndarray, radius: float, acc: np.ndarray) -> np.ndarray:
    """Score the states another simulator went through in one control period, ``qpos``/``qvel``
    (M, S, 2 + N) of the running rows ``run``, with the twin's per-step rule (``kernels.score_block``),
    into ``acc`` and ``live``. Returns, per running row, the step whose state the row keeps: the
    last, or the step its cable broke."""
    sub_acc, sub_live = np.ascontiguousarray(acc[:, run]), live[run].copy()
    kernels.score_block(np.ascontiguousarray(rows.constants[:, run]), np.ascontiguousarray(rows.rx[:, run]),
                        np.ascontiguousarray(rows.ry[:, run]), rows.tx[run], rows.ty[run],
                        np.ascontiguousarray(qpos, dtype=np.float64), np.ascontiguousarray(qvel, dtype=np.float64),
                        np.ascontiguousarray(volts[:, run]), sub_live, step0[run], rows.track_from[run], radius,
                        sub_acc)
    acc[:, run], live[run] = sub_acc, sub_live
    return np.where(sub_live, qpos.shape[1] - 1, sub_acc[kernels.END] - step0[run]).astype(int)


class TwinBackend:
    """The analytic twin over the whole batch, on ``threads`` numba threads (default all; one
    thread for a small batch)."""

    name = "twin"

    def __init__(self, rows: Rows, threads: int | None):
        self.rows, self.threads = rows, threads
        n, b = rows.rx.shape
        self.x, self.y, self.vx, self.vy = (np.zeros(b) for _ in range(4))
        self.p, self.v, self.dx, self.dy, self.reach = (np.zeros((n, b)) for _ in range(5))
        self.scratch = (np.empty(b), np.empty(b), np.empty(b))

    def reset_rows(self, rows: np.ndarray) -> None:
        r = self.rows
        self.x[rows], self.y[rows] = r.home_obj[rows, 0], r.home_obj[rows, 1]
        self.vx[rows] = self.vy[rows] = 0.0
        self.p[:, rows], self.v[:, rows] = r.home_reel[rows].T, 0.0
        kernels.geometry(r.rx, r.ry, self.x, self.y, self.dx, self.dy, self.reach)

    def advance(self, volts: np.ndarray, live: np.ndarray, step0: np.ndarray, substeps: int, radius: float,
                acc: np.ndarray) -> None:
        """``volts`` (N, B): one control period of every live row."""
        r = self.rows
        with kernel_threads(len(live), self.threads):
            kernels.advance(r.constants, r.rx, r.ry, r.tx, r.ty, self.x, self.y, self.vx, self.vy, self.p, self.v,
                            self.dx, self.dy, self.reach, volts, r.intact, live, step0, r.track_from, substeps, radius, acc,
                            *self.scratch)

    def object_rows(self) -> tuple[np.ndarray, ...]:
        """x, y, vx, vy (B,) of the object, contiguous (the observation kernel's layout)."""
        return self.x, self.y, self.vx, self.vy

    def kick(self, rows: np.ndarray, dv: np.ndarray, scale: np.ndarray) -> None:
        """The object's velocity in ``rows`` becomes ``scale`` (M,) x itself + ``dv`` (M, 2) (a push, a mass landing)."""
        self.vx[rows] = self.vx[rows] * scale + dv[:, 0]
        self.vy[rows] = self.vy[rows] * scale + dv[:, 1]

    def state(self) -> TwinState:
        return TwinState(obj_pos=np.stack([self.x, self.y], axis=1), obj_vel=np.stack([self.vx, self.vy], axis=1),
                         reel_pos=self.p.T.copy(), reel_vel=self.v.T.copy(), broken=np.zeros(len(self.x), bool))

    def close(self) -> None:
        """Nothing to release (the twin holds no threads or native handles)."""


class MujocoBackend:
    """Real MuJoCo: each row runs the model compiled from its own parameters (built once per
    distinct system), one ``mujoco.rollout`` call per control period for the running rows.

    A row whose cable broke keeps the state of its break step, as in the twin."""

    name = "mujoco"
    SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS

    def __init__(self, rows: Rows, threads: int | None):
        self.rows = rows
        threads = os.cpu_count() if threads is None else threads
        # nthread=0 runs on the calling thread: the honest single-thread figure.
        self.pool = mj_rollout.Rollout(nthread=threads if threads > 1 else 0)
        self.compiled: dict[CableParams, mujoco.MjModel] = {}
        self.models = [self._model(p) for p in rows.params]
        first = self.models[0]
        self.nq, self.nu = first.nq, first.nu
        self.datas = [mujoco.MjData(first) for _ in range(max(1, threads))]
        self.start = np.zeros((len(rows.params), mujoco.mj_stateSize(first, self.SPEC)))
        self.homes: dict[int, np.ndarray] = {}

    def _model(self, params: CableParams) -> mujoco.MjModel:
        if params not in self.compiled:
            self.compiled[params] = build_model(params)
        return self.compiled[params]

    def _home(self, model: mujoco.MjModel) -> np.ndarray:
        if id(model) not in self.homes:
            data = mujoco.MjData(model)
            mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
            out = np.empty(mujoco.mj_stateSize(model, self.SPEC))
            mujoco.mj_getState(model, data, out, self.SPEC)
            self.homes[id(model)] = out
        return self.homes[id(model)]

    def reset_rows(self, rows: np.ndarray) -> None:
        for b in rows:
            self.models[b] = self._model(self.rows.params[b])
            self.start[b] = self._home(self.models[b])

    def advance(self, volts: np.ndarray, live: np.ndarray, step0: np.ndarray, substeps: int, radius: float,
                acc: np.ndarray) -> None:
        run = np.flatnonzero(live)
        if len(run) == 0:
            return
        m, nq = len(run), self.nq
        ctrl = np.ascontiguousarray(np.broadcast_to(volts[:, run].T[:, None, :], (m, substeps, self.nu)))
        block = np.empty((m, substeps, self.start.shape[1]))
        self.pool.rollout([self.models[b] for b in run], self.datas, self.start[run], ctrl, skip_checks=True,
                          nstep=substeps, control_spec=mujoco.mjtState.mjSTATE_CTRL.value, state=block)
        # full-physics state rows are [time, qpos, qvel, ...]; every joint is a slide, so qvel has
        # qpos's layout [x, y, p_0..p_{N-1}]
        last = score_period(self.rows, run, block[..., 1:1 + nq], block[..., 1 + nq:1 + 2 * nq], volts, live, step0,
                            radius, acc)
        self.start[run] = block[np.arange(m), last]

    def object_rows(self) -> tuple[np.ndarray, ...]:
        """x, y, vx, vy (B,) of the object, contiguous (the observation kernel's layout)."""
        nq = self.nq
        return tuple(np.ascontiguousarray(self.start[:, k]) for k in (1, 2, 1 + nq, 2 + nq))

    def kick(self, rows: np.ndarray, dv: np.ndarray, scale: np.ndarray) -> None:
        """As the twin's: the object's velocity (qvel's first two entries) scaled and pushed."""
        vel = slice(1 + self.nq, 3 + self.nq)
        self.start[rows, vel] = self.start[rows, vel] * scale[:, None] + dv

    def state(self) -> TwinState:
        nq = self.nq
        qpos, qvel = self.start[:, 1:1 + nq], self.start[:, 1 + nq:1 + 2 * nq]
        return TwinState(obj_pos=qpos[:, :2].copy(), obj_vel=qvel[:, :2].copy(), reel_pos=qpos[:, 2:].copy(),
                         reel_vel=qvel[:, 2:].copy(), broken=np.zeros(len(qpos), bool))

    def close(self) -> None:
        self.pool.close()


def warp_backend(rows: Rows, threads: int | None):
    """MuJoCo Warp (:class:`cable_mj.warp_backend.WarpBackend`), imported only when asked for, so the
    package works without the ``warp`` extra."""
    from cable_mj.warp_backend import WarpBackend

    return WarpBackend(rows, threads)


BACKENDS = {"twin": TwinBackend, "mujoco": MujocoBackend, "warp": warp_backend}
