"""PPO's deployed controller: the actor's mean in numpy, read from the controller file, on each
robot's present inputs or (``memory`` "history") on its own memory (:mod:`cable_mj.methods.memory`).
It needs no torch, so scoring or rendering a PPO controller does not import it (training does:
:mod:`~cable_mj.methods.ppo.learner`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cable_mj.envs.observations import check_observations, input_count
from cable_mj.envs.policy import DecentralisedPolicy, NetworkForm
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import load_controller, systems
from cable_mj.io.outputs import show
from cable_mj.methods import memory
from cable_mj.methods.mlp import NumpyMLP
from cable_mj.methods.ppo.config import check_memory
from cable_mj.physics.params import CableParams

#: The ``kind`` of a PPO controller file.
KIND = "ppo"


class PPOController:
    """One robot's deployed policy, the actor's mean: ``V = clip(V_hold + V_max * mlp(inputs),
    -V_max, V_max)``. The actor was most of the study's CPU time, hence float32 (:class:`~cable_mj.methods.mlp.NumpyMLP`)."""

    def __init__(self, weights: dict, params: CableParams, observations: str = "paper"):
        self.network = NumpyMLP(weights, input_count(observations))
        self.hold, self.v_max = params.hold_voltage, params.max_voltage

    def act(self, inputs: np.ndarray) -> np.ndarray:
        return np.clip(self.hold + self.v_max * self.network(inputs), -self.v_max, self.v_max)

    def network_form(self) -> NetworkForm:
        return NetworkForm(tuple(self.network.layers), self.hold, self.v_max, self.v_max)


def team_policy(
    weights: dict, params: CableParams, name: str = "ppo", observations: str = "paper", remembers: str = "none"
) -> DecentralisedPolicy:
    """The one network serving every robot of the team, each on its own robot-frame inputs
    (its ``observations`` set's), or on its own memory of them (``remembers`` "history")."""
    if remembers == "history":
        return memory.team_policy(weights, params, name)
    robot = PPOController(weights, params, observations)
    return DecentralisedPolicy([robot] * params.n_robots, frame="robot", name=name, observations=observations)


def policy_from_file(path, params: CableParams) -> DecentralisedPolicy:
    """A saved PPO controller for ``params.n_robots`` robots (the method registry's loader)."""
    doc = load_controller(path, KIND, params.n_robots)
    try:
        observations = check_observations(doc["controller"].get("observations", "paper"))  # older files: paper
        remembers = check_memory(doc["controller"].get("memory", "none"), observations)  # older files: none
        return team_policy(
            systems(path, doc, 1)[0], params, name=Path(path).stem, observations=observations, remembers=remembers
        )
    except CableMJError as err:
        raise CableMJError(f"ppo controller {show(path)}: {err}") from None
