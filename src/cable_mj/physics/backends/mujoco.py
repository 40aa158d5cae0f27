"""The MuJoCo backend: ``mujoco.rollout`` on a persistent thread pool, one call per control period
for the running episodes, the states scored by the twin's per-step rule."""

from __future__ import annotations

import mujoco
import numba
import numpy as np
from mujoco import rollout as mj_rollout

from cable_mj.physics.backends.base import Rows, score_period
from cable_mj.physics.model import build_model
from cable_mj.physics.params import CableParams
from cable_mj.physics.twin import TwinState


class MujocoBackend:
    """Real MuJoCo: each row runs the model compiled from its own parameters (built once per
    distinct system), one ``mujoco.rollout`` call per control period for the running rows.

    A row whose cable broke keeps the state of its break step, as in the twin."""

    name = "mujoco"
    SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS

    def __init__(self, rows: Rows, threads: int | None):
        self.rows = rows
        threads = numba.config.NUMBA_NUM_THREADS if threads is None else threads  # type: ignore[attr-defined]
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

    def advance(
        self, volts: np.ndarray, live: np.ndarray, step0: np.ndarray, substeps: int, radius: float, acc: np.ndarray
    ) -> None:
        run = np.flatnonzero(live)
        if len(run) == 0:
            return
        m, nq = len(run), self.nq
        ctrl = np.ascontiguousarray(np.broadcast_to(volts[:, run].T[:, None, :], (m, substeps, self.nu)))
        block = np.empty((m, substeps, self.start.shape[1]))
        self.pool.rollout(
            [self.models[b] for b in run],
            self.datas,
            self.start[run],
            ctrl,
            skip_checks=True,
            nstep=substeps,
            control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
            state=block,
        )
        # full-physics state rows are [time, qpos, qvel, ...]; every joint is a slide, so qvel has
        # qpos's layout [x, y, p_0..p_{N-1}]
        last = score_period(
            self.rows, run, block[..., 1 : 1 + nq], block[..., 1 + nq : 1 + 2 * nq], volts, live, step0, radius, acc
        )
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
        qpos, qvel = self.start[:, 1 : 1 + nq], self.start[:, 1 + nq : 1 + 2 * nq]
        return TwinState(
            obj_pos=qpos[:, :2].copy(),
            obj_vel=qvel[:, :2].copy(),
            reel_pos=qpos[:, 2:].copy(),
            reel_vel=qvel[:, 2:].copy(),
            broken=np.zeros(len(qpos), bool),
        )

    def close(self) -> None:
        self.pool.close()
