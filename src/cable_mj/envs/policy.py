"""Decentralised team policies: robot i is handed row i of the inputs and nothing else.

A :class:`RobotController` maps one robot's scaled inputs (B, 4; or its observation set's
width, :data:`cable_mj.envs.observations.OBSERVATION_SETS`) to its voltages (B,). It may
hold different parameters per batch row (a GA population is a batch of parameter sets). A
:class:`DecentralisedPolicy` calls robot i's controller on ``inputs[:, i, :]`` only, so no
controller can read another robot's inputs: communication is impossible by construction. A
subclass may run every robot in one call where each output row is computed from its own input
row alone (:class:`cable_mj.methods.gfs.fuzzy.FuzzyTeamPolicy`, one fuzzy kernel call per period).

A controller may also have ``brief(briefing)``: the evaluator hands it a :class:`Briefing` as
episodes start, what every robot of the team knows before it moves (the same for each robot,
so it carries no message from one to another). The decentralised bound
(:mod:`cable_mj.methods.bound`) plans from it; the learned controllers have no ``brief``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from cable_mj.envs.observations import check_frame, check_frames, check_observations, input_count
from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams


@dataclasses.dataclass(frozen=True)
class Briefing:
    """What every robot knows as the episodes of ``rows`` (of a batch of ``batch``) start: each
    row's system (``physics``: layout, object, cables, motors; the episode's own draw), its
    target at the start (R, 2) and its control delay in periods (R,). Not the faults to come,
    not the sensor noise's draws, nothing another robot sees."""

    batch: int
    rows: np.ndarray
    physics: list
    targets: np.ndarray
    delay: np.ndarray


@dataclasses.dataclass(frozen=True)
class NetworkForm:
    """One robot's deployed network, as the compiled loop runs it (:mod:`cable_mj.envs.network_kernel`):
    ``V = clip(hold + scale * net(x), -v_max, v_max)``, ``net`` the tanh MLP of ``layers``, (w (in,
    out), b (out,)) pairs of one dtype, the last layer one output wide. A controller offers it as
    ``network_form()``."""

    layers: tuple
    hold: float
    scale: float
    v_max: float

    def signature(self) -> tuple:
        """What robots must share to run in one kernel: the layer shapes, the dtype, the output map."""
        return tuple(w.shape for w, _ in self.layers), self.layers[0][0].dtype, self.hold, self.scale, self.v_max


class RobotController(Protocol):
    def act(self, inputs: np.ndarray) -> np.ndarray:
        """(B, 4) scaled inputs -> (B,) voltages."""


def check_team_inputs(inputs: np.ndarray, n_robots: int, observations: str) -> None:
    """A one-line error unless ``inputs`` is (B, N, K), K the observation set's width."""
    if inputs.ndim != 3 or inputs.shape[1] != n_robots or inputs.shape[2] != input_count(observations):
        raise CableMJError(f"policy for {n_robots} robots got inputs of shape {inputs.shape}")


class DecentralisedPolicy:
    """N robot controllers side by side; ``frame`` says which velocity inputs they expect (one
    frame, or one per robot for a mixed team, :mod:`cable_mj.methods.team`), ``observations``
    which observation set (:data:`cable_mj.envs.observations.OBSERVATION_SETS`)."""

    def __init__(
        self, controllers: Sequence[RobotController], frame="world", name: str = "policy", observations: str = "paper"
    ):
        check_frames(frame, (1, len(controllers)))
        self.controllers = list(controllers)
        self.frame = frame
        self.name = name
        self.observations = check_observations(observations)

    @property
    def n_robots(self) -> int:
        return len(self.controllers)

    def brief(self, briefing: Briefing) -> None:
        """Hand the briefing to every controller that takes one (each robot gets the same)."""
        for controller in {id(c): c for c in self.controllers}.values():
            if hasattr(controller, "brief"):
                controller.brief(briefing)

    def check_inputs(self, inputs: np.ndarray) -> None:
        check_team_inputs(inputs, self.n_robots, self.observations)

    def kernel(self, batch: int):
        """The compiled form (:mod:`cable_mj.envs.compiled`): the one controller's own when every
        robot runs it and it has one (``kernel(batch)``); the networks' when every robot's
        controller is a network (``network_form()``, :mod:`cable_mj.envs.network_kernel`); else None."""
        first = self.controllers[0]
        if all(c is first for c in self.controllers) and hasattr(first, "kernel"):
            return first.kernel(batch)
        if not all(hasattr(c, "network_form") for c in self.controllers):
            return None
        from cable_mj.envs.network_kernel import team_kernel  # numba, only when a loop is compiled

        distinct: list = list({id(c): c for c in self.controllers}.values())  # network_form: checked above
        index = {id(c): k for k, c in enumerate(distinct)}
        return team_kernel([c.network_form() for c in distinct], [index[id(c)] for c in self.controllers])

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """(B, N, K) scaled inputs (K: the observation set's width) -> (B, N) voltages."""
        self.check_inputs(inputs)
        out = np.empty(inputs.shape[:2])
        for i, controller in enumerate(self.controllers):
            out[:, i] = controller.act(np.ascontiguousarray(inputs[:, i, :]))
        return out


class TeamPolicy:
    """A team-level policy: ``act`` maps the whole team's inputs (B, N, 4) to voltages (B, N),
    so each robot's voltage may depend on every robot's inputs. What SB3 and TorchRL learn by
    default; it is **centralised** (``label``), to be marked so in every table, and it is scored
    by :func:`cable_mj.envs.rollout.run_episodes` like any policy."""

    label = "centralised"
    observations = "paper"

    def __init__(self, act, n_robots: int, frame: str = "world", name: str = "team"):
        check_frame(frame)
        self.act, self.n_robots, self.frame, self.name = act, n_robots, frame, name

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        if inputs.ndim != 3 or inputs.shape[1] != self.n_robots or inputs.shape[2] != 4:
            raise CableMJError(f"team policy for {self.n_robots} robots got inputs of shape {inputs.shape}")
        volts = np.asarray(self.act(inputs), dtype=float)
        if volts.shape != inputs.shape[:2]:
            raise CableMJError(
                f"team policy {self.name!r} returned voltages of shape {volts.shape}, expected {inputs.shape[:2]}"
            )
        return volts


def check_policy(policy) -> None:
    """What the evaluator needs of a policy, or a one-line error naming what is missing: a
    callable with a ``frame`` ("world" or "robot": which velocity inputs it reads)."""
    if not callable(policy):
        raise CableMJError(f"policy {policy!r} is not callable; a team policy maps inputs (B, N, 4) to volts (B, N)")
    if not hasattr(policy, "frame"):
        raise CableMJError(
            f'policy {type(policy).__name__} has no attribute \'frame\' ("world" or "robot"), '
            "which the evaluator needs; wrap it in cable_mj.envs.policy.TeamPolicy or DecentralisedPolicy"
        )
    if isinstance(policy.frame, str):
        check_frame(policy.frame)
    check_observations(getattr(policy, "observations", "paper"))


class BaselineController:
    """Hand-written baseline (not a learned method): reel in when the object is farther than the
    target, proportionally, on top of the voltage that holds the home tension.

    Each robot servoes its own rho_i to zero; three or more such distances pin the object to
    the target. No velocity feedback: the object's fast cable oscillation aliases at 50 Hz.
    """

    def __init__(self, params: CableParams, gain_v_per_m: float = 600.0):
        self.scale = params.rho_scale
        self.hold = params.hold_voltage
        self.gain = gain_v_per_m
        self.v_max = params.max_voltage

    def act(self, inputs: np.ndarray) -> np.ndarray:
        rho = inputs[:, 0] * self.scale
        return np.clip(self.hold + self.gain * rho, -self.v_max, self.v_max)

    def kernel(self, batch: int):
        from cable_mj.envs.compiled import baseline_act  # numba, only when a loop is compiled

        return baseline_act, (self.scale, self.hold, self.gain, self.v_max)


def baseline_policy(params: CableParams) -> DecentralisedPolicy:
    robot = BaselineController(params)
    return DecentralisedPolicy([robot] * params.n_robots, frame="world", name="baseline")
