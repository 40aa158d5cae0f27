"""The import paths of cable_mj 0.1 (a flat package), still importable after the move to layers
in 0.2: ``import cable_mj.batch`` gives :mod:`cable_mj.envs.batch` itself (one module under two
names, so ``isinstance`` and module state agree) and a DeprecationWarning naming the new path.
CHANGELOG.md lists the moves."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: Old module (under cable_mj) -> where it lives now.
MOVED = {
    "backends": "physics.backends",
    "batch": "envs.batch",
    "compare": "reports.compare",
    "compose": "physics.compose",
    "controller_io": "io.controller_files",
    "crosscheck": "reports.crosscheck",
    "fuzzy": "methods.gfs.fuzzy",
    "gfs": "methods.gfs.ga",
    "gfs_config": "methods.gfs.config",
    "inputs": "io.readers",
    "intervals": "reports.intervals",
    "kernels": "physics.kernels",
    "ladder": "reports.ladder",
    "marl": "envs.marl",
    "model": "physics.model",
    "objective": "methods.objective",
    "observations": "envs.observations",
    "oracle": "methods.oracle.planner",
    "outputs": "io.outputs",
    "package_data": "io.package_data",
    "params": "physics.params",
    "parts": "reports.parts",
    "paths": "envs.moving_targets",
    "plots": "reports.plots",
    "policy": "envs.policy",
    "ppo": "methods.ppo.learner",
    "ppo_config": "methods.ppo.config",
    "qlearning": "methods.qlearn.learner",
    "qlearning_config": "methods.qlearn.config",
    "registration": "envs.registration",
    "render": "reports.render",
    "rollout": "envs.rollout",
    "scale": "reports.scale",
    "scenarios": "envs.target_sets",
    "study": "reports.study",
    "suite": "envs.suite",
    "sweep": "reports.sweep",
    "sweep_files": "reports.sweep_files",
    "sweep_report": "reports.sweep_report",
    "tasks": "envs.tasks",
    "tracking": "reports.tracking",
    "training": "methods.training",
    "twin": "physics.twin",
    "warp_backend": "physics.backends.warp",
}


class MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``cable_mj.<old>`` (and ``cable_mj.suite.cable``: below a moved package) and hands back
    the module at its new path."""

    @staticmethod
    def new_name(fullname: str) -> str | None:
        prefix, _, rest = fullname.partition(".")
        head, _, tail = rest.partition(".")
        if prefix != "cable_mj" or head not in MOVED:
            return None
        return f"cable_mj.{MOVED[head]}" + (f".{tail}" if tail else "")

    def find_spec(self, fullname, path=None, target=None):
        return importlib.util.spec_from_loader(fullname, self) if self.new_name(fullname) else None

    def create_module(self, spec):
        new = self.new_name(spec.name)
        warnings.warn(f"{spec.name} moved to {new} (cable_mj 0.2)", DeprecationWarning, stacklevel=2)
        module = importlib.import_module(new)
        spec.loader_state = module.__spec__  # the import system overwrites __spec__; put it back
        return module

    def exec_module(self, module) -> None:
        module.__spec__ = module.__spec__.loader_state


def install() -> None:
    if not any(isinstance(f, MovedModules) for f in sys.meta_path):
        sys.meta_path.insert(0, MovedModules())  # before an editable install's finder of the old tree
