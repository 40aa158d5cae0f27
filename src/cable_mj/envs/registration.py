"""Gymnasium ids of the suite, registered on ``import cable_mj`` without importing the
environments (Gymnasium loads ``cable_mj.envs.gymnasium`` on the first ``make``), so the import stays light.

One id per task and team: ``cable_mj/Reach3-v0``, ``cable_mj/Reach5-v0`` (the paper's teams) and
``cable_mj/Reach-v0`` (any team, through ``n_robots=`` or ``robot_positions=``); every other task
of :data:`cable_mj.envs.tasks.TASKS` likewise (``reach-random`` -> ``cable_mj/ReachRandom5-v0``)."""

from __future__ import annotations

import gymnasium

from cable_mj.envs.tasks import TASKS

#: id -> keyword arguments of :class:`cable_mj.envs.gymnasium.CableEnv` / :class:`cable_mj.envs.gymnasium.CableVectorEnv`.
IDS = {
    f"cable_mj/{task.camel()}{n}-v0": {"task": task.name, **({"n_robots": n} if n else {})}
    for task in TASKS.values()
    for n in ("", 3, 5)
}


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent)."""
    for env_id, kwargs in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="cable_mj.envs.gymnasium:CableEnv",
                vector_entry_point="cable_mj.envs.gymnasium:CableVectorEnv",
                kwargs=kwargs,
            )
