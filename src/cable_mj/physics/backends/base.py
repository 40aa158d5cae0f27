"""What every backend shares: the environment's per-episode tables (:class:`Rows`) and the
scoring of another simulator's states with the twin's per-step rule (:func:`score_period`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from cable_mj.physics import kernels
from cable_mj.physics.params import CableParams


@dataclasses.dataclass
class Rows:
    """Per-episode tables the environment keeps and the backends read (all batch-last for the
    kernels, except the batch-first copies used by observations)."""

    params: list  # CableParams per row (rows sharing a system share the object)
    constants: np.ndarray  # (NC, B)
    rx: np.ndarray  # (N, B) robot x
    ry: np.ndarray  # (N, B) robot y
    robots: np.ndarray  # (B, N, 2)
    home_obj: np.ndarray  # (B, 2)
    home_reel: np.ndarray  # (B, N)
    hold: np.ndarray  # (B,) the voltage that holds the home tension
    tx: np.ndarray  # (B,) target x
    ty: np.ndarray  # (B,) target y
    track_from: np.ndarray  # (B,) first physics step counted by the tracking metrics
    intact: np.ndarray  # (N, B) 1.0 per cable, 0.0 once it snapped (a fault; the twin only)

    @classmethod
    def empty(cls, params: CableParams, batch: int) -> Rows:
        n = params.n_robots
        return cls(
            [params] * batch,
            np.zeros((kernels.N_CONSTANTS, batch)),
            np.zeros((n, batch)),
            np.zeros((n, batch)),
            np.zeros((batch, n, 2)),
            np.zeros((batch, 2)),
            np.zeros((batch, n)),
            np.zeros(batch),
            np.zeros(batch),
            np.zeros(batch),
            np.zeros(batch, dtype=np.int64),
            np.ones((n, batch)),
        )


def score_period(
    rows: Rows,
    run: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    volts: np.ndarray,
    live: np.ndarray,
    step0: np.ndarray,
    radius: float,
    acc: np.ndarray,
) -> np.ndarray:
    """Score the states another simulator went through in one control period, ``qpos``/``qvel``
    (M, S, 2 + N) of the running rows ``run``, with the twin's per-step rule (``kernels.score_block``),
    into ``acc`` and ``live``. Returns, per running row, the step whose state the row keeps: the
    last, or the step its cable broke."""
    sub_acc, sub_live = np.ascontiguousarray(acc[:, run]), live[run].copy()
    kernels.score_block(
        np.ascontiguousarray(rows.constants[:, run]),
        np.ascontiguousarray(rows.rx[:, run]),
        np.ascontiguousarray(rows.ry[:, run]),
        rows.tx[run],
        rows.ty[run],
        np.ascontiguousarray(qpos, dtype=np.float64),
        np.ascontiguousarray(qvel, dtype=np.float64),
        np.ascontiguousarray(volts[:, run]),
        sub_live,
        step0[run],
        rows.track_from[run],
        radius,
        sub_acc,
    )
    acc[:, run], live[run] = sub_acc, sub_live
    return np.where(sub_live, qpos.shape[1] - 1, sub_acc[kernels.END] - step0[run]).astype(int)
