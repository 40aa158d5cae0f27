"""The analytic twin backend: structure-of-arrays state, SIMD lanes over episodes, chunks over
threads, scoring fused into the step (:mod:`cable_mj.physics.kernels`)."""

from __future__ import annotations

import numpy as np

from cable_mj.physics import kernels
from cable_mj.physics.backends.base import Rows
from cable_mj.physics.twin import TwinState, kernel_threads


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

    def advance(
        self, volts: np.ndarray, live: np.ndarray, step0: np.ndarray, substeps: int, radius: float, acc: np.ndarray
    ) -> None:
        """``volts`` (N, B): one control period of every live row."""
        r = self.rows
        with kernel_threads(len(live), self.threads):
            kernels.advance(
                r.constants,
                r.rx,
                r.ry,
                r.tx,
                r.ty,
                self.x,
                self.y,
                self.vx,
                self.vy,
                self.p,
                self.v,
                self.dx,
                self.dy,
                self.reach,
                volts,
                r.intact,
                live,
                step0,
                r.track_from,
                substeps,
                radius,
                acc,
                *self.scratch,
            )

    def object_rows(self) -> tuple[np.ndarray, ...]:
        """x, y, vx, vy (B,) of the object, contiguous (the observation kernel's layout)."""
        return self.x, self.y, self.vx, self.vy

    def kick(self, rows: np.ndarray, dv: np.ndarray, scale: np.ndarray) -> None:
        """The object's velocity in ``rows`` becomes ``scale`` (M,) x itself + ``dv`` (M, 2) (a push, a mass landing)."""
        self.vx[rows] = self.vx[rows] * scale + dv[:, 0]
        self.vy[rows] = self.vy[rows] * scale + dv[:, 1]

    def state(self) -> TwinState:
        return TwinState(
            obj_pos=np.stack([self.x, self.y], axis=1),
            obj_vel=np.stack([self.vx, self.vy], axis=1),
            reel_pos=self.p.T.copy(),
            reel_vel=self.v.T.copy(),
            broken=np.zeros(len(self.x), bool),
        )

    def close(self) -> None:
        """Nothing to release (the twin holds no threads or native handles)."""
