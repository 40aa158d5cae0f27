"""MuJoCo Warp behind :class:`cable_mj.envs.batch.BatchEnv` (``backend="warp"``): every row of the
batch is a world of one MuJoCo Warp model, on Warp's default device (the GPU where there is one,
else the CPU). Needs the ``warp`` extra (``pip install 'cable_mj[warp]'``); Warp is imported only
when this backend is built, so the package works without it.

- **One model for every row.** Rows may run different physics (robot layouts, domain
  randomisation): the model fields in which their compiled models differ get one copy per world
  (MuJoCo Warp's batched fields, ``put_model(batch_sizes=...)``), filled from each row's own
  compiled model, so the batch still steps as one. Every CableParams field that a row may change
  lands in batchable fields; a difference in a field Warp cannot batch is a one-line error.
  Keyframes are not compared (the backend sets the home state itself).
- **One captured graph per control period**: ``substeps`` calls of ``mujoco_warp.step``, each
  followed by a copy of qpos and qvel into an (S, B, 2 + N) block, captured once and replayed
  every period (a CUDA graph on a GPU; on the CPU Warp replays the recorded launches in C++,
  instead of a Python launch per kernel of every step).
- **Scored like the mujoco backend**: the block comes back once per period and
  :func:`cable_mj.physics.backends.score_period` scores every step with the twin's rule. Each row's state
  is kept on the host, as Warp computed it, and written to the device before each period: a row
  that broke keeps its break-step state, and rows that do not run come back untouched.

Warp computes in float32; the test suite (tests/test_warp_backend.py) bounds how far that moves
the scores from the mujoco backend's float64. ``threads`` does not apply: Warp's CPU kernels run
on one thread, and on a GPU the device schedules the worlds.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.physics.backends.base import Rows, score_period
from cable_mj.physics.model import build_model
from cable_mj.physics.params import CableParams
from cable_mj.physics.twin import TwinState

INSTALL_HINT = "pip install 'cable_mj[warp]'"


def import_warp():
    """(warp, mujoco_warp), or a one-line error naming the extra to install."""
    try:
        import mujoco_warp
        import warp
    except ImportError as err:
        raise CableMJError(
            f"the warp backend needs MuJoCo Warp ({err.name} is not installed): {INSTALL_HINT}"
        ) from None
    warp.config.log_level = warp.LOG_WARNING  # its per-module load lines would bury the progress bar
    return warp, mujoco_warp


def _comparable(value):
    """What the structural comparison tests for equality: arrays by shape, type and a digest of
    their bytes; None for what is not physics (callbacks)."""
    if hasattr(value, "numpy"):
        array = value.numpy()
        return array.shape, array.dtype.str, hashlib.blake2b(array.tobytes(), digest_size=16).digest()
    if isinstance(value, tuple):
        return tuple(_comparable(v) for v in value)
    if dataclasses.is_dataclass(value):
        return tuple((f.name, _comparable(getattr(value, f.name))) for f in dataclasses.fields(value))
    if isinstance(value, (bool, int, float, np.integer, np.floating)) or value is None:
        return value
    return None


@dataclasses.dataclass
class _Fields:
    """One system's MuJoCo Warp model, split: ``batched`` holds the fields Warp can give a copy per
    world (shape (1, ...)), ``fixed`` the rest (what every row of a batch must share)."""

    batched: dict
    fixed: dict

    @classmethod
    def of(cls, model, spec: dict) -> _Fields:
        batched, fixed = {}, {}
        for name, batchable in spec.items():
            value = getattr(model, name)
            if batchable:
                batched[name] = value.numpy()
            elif not name.startswith("key_"):
                fixed[name] = _comparable(value)
        return cls(batched, fixed)


def _field_spec(mjw) -> dict:
    """Model field name -> whether MuJoCo Warp can batch it (its array spec's shape starts with ``*``)."""
    return {f.name: tuple(getattr(f.type, "shape", ()) or ())[:1] == ("*",) for f in dataclasses.fields(mjw.Model)}


class WarpBackend:
    """Every row a world of one MuJoCo Warp model; see the module docstring."""

    name = "warp"

    def __init__(self, rows: Rows, threads: int | None):
        del threads  # see the module docstring
        self.wp, self.mjw = import_warp()
        self.rows = rows
        self.device = self.wp.get_device()
        self.host_model = build_model(rows.params[0])
        self.spec = _field_spec(self.mjw)
        self.systems: dict[CableParams, _Fields] = {}
        self.base = self._system(rows.params[0])
        self.batched: set[str] = set()
        self.tables: dict[str, np.ndarray] = {}  # batched field -> (B, ...) host copy, one entry per world
        batch, self.nq = len(rows.params), self.host_model.nq
        with self.wp.ScopedDevice(self.device):
            self.model = self.mjw.put_model(self.host_model)
            self.data = self.mjw.make_data(self.host_model, nworld=batch)
        self.qpos = np.zeros((batch, self.nq), np.float32)
        self.qvel = np.zeros((batch, self.nq), np.float32)
        self.graph = None
        self.block: tuple = ()

    def _system(self, params: CableParams) -> _Fields:
        if params not in self.systems:
            with self.wp.ScopedDevice("cpu"):
                fields = _Fields.of(self.mjw.put_model(build_model(params)), self.spec)
            if self.systems:
                differ = [name for name, value in fields.fixed.items() if value != self.base.fixed[name]]
                if differ:
                    raise CableMJError(
                        f"the warp backend cannot give episodes different {', '.join(differ)} (MuJoCo "
                        f"Warp does not batch these model fields); run them in separate batches"
                    )
            self.systems[params] = fields
        return self.systems[params]

    def reset_rows(self, rows: np.ndarray) -> None:
        r = self.rows
        groups: dict[CableParams, list] = {}
        for b in rows:
            groups.setdefault(r.params[b], []).append(b)
        systems = {p: self._system(p) for p in groups}
        differ = {
            name
            for fields in systems.values()
            for name, value in fields.batched.items()
            if not np.array_equal(value, self.base.batched[name])
        }
        if not differ <= self.batched:
            self._batch_fields(self.batched | differ)
        for name in self.batched:
            for p, sel in groups.items():
                self.tables[name][sel] = systems[p].batched[name][0]
            getattr(self.model, name).assign(self.tables[name])
        self.qpos[rows] = np.concatenate([r.home_obj[rows], r.home_reel[rows]], axis=1)
        self.qvel[rows] = 0.0
        warmstart = self.data.qacc_warmstart.numpy()
        warmstart[rows] = 0.0  # as in a fresh MjData: the solver starts from zero
        self.data.qacc_warmstart.assign(warmstart)

    def _batch_fields(self, names: set[str]) -> None:
        """Rebuild the model with a copy per world of ``names`` (the graph recorded the old one)."""
        batch = len(self.rows.params)
        for name in names - self.batched:
            self.tables[name] = np.repeat(self.base.batched[name], batch, axis=0)
        with self.wp.ScopedDevice(self.device):
            self.model = self.mjw.put_model(self.host_model, batch_sizes={name: batch for name in names})
        for name in names:
            getattr(self.model, name).assign(self.tables[name])
        self.batched, self.graph = set(names), None

    def _capture(self, substeps: int) -> None:
        """Record one control period: ``substeps`` steps, each state copied into the block."""
        wp, mjw, data = self.wp, self.mjw, self.data
        batch = len(self.rows.params)
        size = batch * self.nq
        with wp.ScopedDevice(self.device):
            self.block = tuple(wp.zeros((substeps, batch, self.nq), dtype=float) for _ in ("qpos", "qvel"))
            mjw.step(self.model, data)  # load every kernel first: a capture cannot compile
            with wp.ScopedCapture() as capture:
                for s in range(substeps):
                    mjw.step(self.model, data)
                    wp.copy(self.block[0], data.qpos, dest_offset=s * size, count=size)
                    wp.copy(self.block[1], data.qvel, dest_offset=s * size, count=size)
        self.graph = capture.graph

    def advance(
        self, volts: np.ndarray, live: np.ndarray, step0: np.ndarray, substeps: int, radius: float, acc: np.ndarray
    ) -> None:
        run = np.flatnonzero(live)
        if len(run) == 0:
            return
        if self.graph is None or not self.block or self.block[0].shape[0] != substeps:
            self._capture(substeps)
        self.data.qpos.assign(self.qpos)
        self.data.qvel.assign(self.qvel)
        self.data.ctrl.assign(np.ascontiguousarray(volts.T, dtype=np.float32))
        self.wp.capture_launch(self.graph)
        qpos, qvel = (a.numpy()[:, run].transpose(1, 0, 2) for a in self.block)  # (M, S, nq)
        last = score_period(self.rows, run, qpos, qvel, volts, live, step0, radius, acc)
        rows = np.arange(len(run))
        self.qpos[run], self.qvel[run] = qpos[rows, last], qvel[rows, last]

    def object_rows(self) -> tuple[np.ndarray, ...]:
        """x, y, vx, vy (B,) of the object, contiguous float64 (the observation kernel's layout)."""
        return tuple(np.ascontiguousarray(a[:, k], dtype=np.float64) for a in (self.qpos, self.qvel) for k in (0, 1))

    def state(self) -> TwinState:
        qpos, qvel = self.qpos.astype(np.float64), self.qvel.astype(np.float64)
        return TwinState(
            obj_pos=qpos[:, :2],
            obj_vel=qvel[:, :2],
            reel_pos=qpos[:, 2:].copy(),
            reel_vel=qvel[:, 2:].copy(),
            broken=np.zeros(len(qpos), bool),
        )

    def close(self) -> None:
        """Drop the device arrays and the graph now rather than at garbage collection."""
        self.graph = self.model = self.data = None
        self.block = ()
