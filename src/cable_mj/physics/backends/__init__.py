"""The simulators behind :class:`cable_mj.envs.batch.BatchEnv`: each advances a batch of episodes by
one control period and scores every physics step with the same kernel.

- ``twin``: the analytic twin (:mod:`cable_mj.physics.kernels`), structure-of-arrays state, SIMD lanes
  over episodes, chunks over threads, scoring fused into the step;
- ``mujoco``: real MuJoCo, ``mujoco.rollout`` on a persistent thread pool, one call per control
  period for the running episodes; the block of states that comes back is scored by
  ``kernels.score_block``, the twin's per-step rule;
- ``warp``: MuJoCo Warp, every row a world of one model, one captured graph per control period,
  scored the same way (:mod:`cable_mj.physics.backends.warp`; needs the ``warp`` extra).

All read the environment's per-episode tables (:class:`Rows`) and report the current state as
a :class:`~cable_mj.physics.twin.TwinState`. Rows of episodes that are not running are left untouched.
"""

from __future__ import annotations

from cable_mj.physics.backends.base import Rows, score_period
from cable_mj.physics.backends.mujoco import MujocoBackend
from cable_mj.physics.backends.twin import TwinBackend

__all__ = ["BACKENDS", "MujocoBackend", "Rows", "TwinBackend", "score_period", "warp_backend"]


def warp_backend(rows: Rows, threads: int | None):
    """MuJoCo Warp (:class:`cable_mj.physics.backends.warp.WarpBackend`), imported only when asked for, so the
    package works without the ``warp`` extra."""
    from cable_mj.physics.backends.warp import WarpBackend

    return WarpBackend(rows, threads)


BACKENDS = {"twin": TwinBackend, "mujoco": MujocoBackend, "warp": warp_backend}
