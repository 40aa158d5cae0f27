"""The environment layer: one batched environment (:class:`cable_mj.envs.batch.BatchEnv`) under
every loop, and its views: Gymnasium (:mod:`~cable_mj.envs.gymnasium`), PettingZoo
(:mod:`~cable_mj.envs.marl`), the dm_control-style suite (:mod:`cable_mj.envs.suite`); the
tasks, what each robot observes, the seeded target sets and moving targets, and the closed-loop
evaluator (:mod:`~cable_mj.envs.rollout`).

``cable_mj.envs`` was the Gymnasium module before 0.2; its names still resolve here, with a
DeprecationWarning (use :mod:`cable_mj.envs.gymnasium`)."""

from __future__ import annotations

import importlib
import warnings


def __getattr__(name: str):
    module = importlib.import_module("cable_mj.envs.gymnasium")
    if name.startswith("_") or not hasattr(module, name):
        raise AttributeError(f"module 'cable_mj.envs' has no attribute {name!r}")
    warnings.warn(f"cable_mj.envs.{name} moved to cable_mj.envs.gymnasium.{name}", DeprecationWarning, stacklevel=2)
    return getattr(module, name)
