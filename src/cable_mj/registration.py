"""Gymnasium ids of the suite, registered on ``import cable_mj`` without importing the
environments (Gymnasium loads ``cable_mj.envs`` on the first ``make``), so the import stays light."""

from __future__ import annotations

import gymnasium

#: id -> keyword arguments of :class:`cable_mj.envs.CableEnv` / :class:`cable_mj.envs.CableVectorEnv`.
IDS = {"cable_mj/Reach-v0": {}, "cable_mj/Reach3-v0": {"n_robots": 3}, "cable_mj/Reach5-v0": {"n_robots": 5}}


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent)."""
    for env_id, kwargs in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="cable_mj.envs:CableEnv",
                               vector_entry_point="cable_mj.envs:CableVectorEnv", kwargs=kwargs)
