"""A saved student, read back: the shared network on each robot's own memory
(:mod:`cable_mj.methods.memory`)."""

from __future__ import annotations

from pathlib import Path

from cable_mj.envs.policy import DecentralisedPolicy
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import load_controller, systems
from cable_mj.io.outputs import show
from cable_mj.methods.memory import team_policy
from cable_mj.physics.params import CableParams

#: The ``kind`` of a student controller file.
KIND = "student"


def policy_from_file(path, params: CableParams) -> DecentralisedPolicy:
    """A saved student for ``params.n_robots`` robots (the method registry's loader)."""
    doc = load_controller(path, KIND)
    try:
        return team_policy(systems(path, doc, 1)[0], params, name=Path(path).stem)
    except CableMJError as err:
        raise CableMJError(f"student controller {show(path)}: {err}") from None
