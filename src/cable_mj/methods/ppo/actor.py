"""PPO's deployed controller: the actor's mean in numpy, read from the controller file. It needs
no torch, so scoring or rendering a PPO controller does not import it (training does:
:mod:`~cable_mj.methods.ppo.learner`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cable_mj.envs.observations import check_observations, input_count
from cable_mj.envs.policy import DecentralisedPolicy
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import load_controller, systems
from cable_mj.io.outputs import show
from cable_mj.physics.params import CableParams

#: The ``kind`` of a PPO controller file.
KIND = "ppo"


class NumpyMLP:
    """A trained tanh MLP with one output, in numpy (float32: the precision torch trained it in,
    and numpy's float32 tanh is vectorised where its float64 one is not). ``weights``:
    ``{"layers": [{"w": (in, out), "b": (out,)}, ...]}``, checked to chain ``inputs`` -> ... -> 1."""

    def __init__(self, weights: dict, inputs: int):
        try:
            self.layers = [
                (np.asarray(layer["w"], dtype=np.float32), np.asarray(layer["b"], dtype=np.float32))
                for layer in weights["layers"]
            ]
        except (KeyError, TypeError, ValueError) as err:
            raise CableMJError(f"malformed network ({err!r})") from None
        if not all(np.all(np.isfinite(w)) and np.all(np.isfinite(b)) for w, b in self.layers):
            raise CableMJError("network holds NaN or infinite weights")
        sizes = [inputs] + [b.shape[0] for _, b in self.layers]
        if sizes[-1] != 1 or any(w.shape != (a, c) for (w, _), a, c in zip(self.layers, sizes[:-1], sizes[1:])):
            raise CableMJError(f"network layers do not chain {inputs} -> ... -> 1: {[w.shape for w, _ in self.layers]}")
        self.inputs = inputs

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """(B, inputs) -> (B,) float64."""
        h = x.astype(np.float32)
        for w, b in self.layers[:-1]:
            h = np.tanh(h @ w + b)
        w, b = self.layers[-1]
        return (h @ w + b)[:, 0].astype(float)


class PPOController:
    """One robot's deployed policy, the actor's mean: ``V = clip(V_hold + V_max * mlp(inputs),
    -V_max, V_max)``. The actor was most of the study's CPU time, hence float32 (:class:`NumpyMLP`)."""

    def __init__(self, weights: dict, params: CableParams, observations: str = "paper"):
        self.network = NumpyMLP(weights, input_count(observations))
        self.hold, self.v_max = params.hold_voltage, params.max_voltage

    def act(self, inputs: np.ndarray) -> np.ndarray:
        return np.clip(self.hold + self.v_max * self.network(inputs), -self.v_max, self.v_max)


def team_policy(
    weights: dict, params: CableParams, name: str = "ppo", observations: str = "paper"
) -> DecentralisedPolicy:
    """The one network serving every robot of the team, each on its own robot-frame inputs
    (its ``observations`` set's)."""
    robot = PPOController(weights, params, observations)
    return DecentralisedPolicy([robot] * params.n_robots, frame="robot", name=name, observations=observations)


def policy_from_file(path, params: CableParams) -> DecentralisedPolicy:
    """A saved PPO controller for ``params.n_robots`` robots (the method registry's loader)."""
    doc = load_controller(path, KIND, params.n_robots)
    try:
        observations = check_observations(doc["controller"].get("observations", "paper"))  # older files: paper
        return team_policy(systems(path, doc, 1)[0], params, name=Path(path).stem, observations=observations)
    except CableMJError as err:
        raise CableMJError(f"ppo controller {show(path)}: {err}") from None
