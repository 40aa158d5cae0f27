"""A robot's memory of its own recent past, and a network on it: the deployed controller of the
learners with memory (the student, :mod:`cable_mj.methods.student`, and PPO with ``memory
"history"``, :mod:`cable_mj.methods.ppo`).

A robot with only the present inputs cannot tell a heavy object from a light one, or a fast
motor from a slow one: the same inputs call for different voltages. Its own recent past can:
how far its reel moved and how much current its motor drew under the voltages it chose. So
each robot keeps a **window** of its last :data:`WINDOW` observations (the ``proprio`` set: the
paper's four inputs and its own reel length, reel speed and motor current) and of the commands
it gave, where the target lay when it started, a clock (the time since its episode started) and
a fit of its own motor to all its readings so far. :class:`History` is that memory for
a batch of robots; it starts afresh for the rows of each new episode (``brief``, which the
evaluator calls as episodes start), so a controller never carries one episode's past into the
next. Nothing in it comes from another robot.

The network maps the memory's :func:`feature_count` numbers to the command, in units of the
voltage limit from the hold voltage, like PPO's actor. It runs in numpy (float32), so scoring
a learner with memory needs no torch.
"""

from __future__ import annotations

import math

import numpy as np

from cable_mj.envs.observations import input_count
from cable_mj.envs.policy import Briefing, DecentralisedPolicy
from cable_mj.envs.tasks import MAX_DELAY
from cable_mj.errors import CableMJError
from cable_mj.methods.mlp import NumpyMLP
from cable_mj.methods.motor_fit import MotorFit
from cable_mj.physics.params import CableParams

#: The observation set a robot with memory reads (its own reel and motor are what tell the physics apart).
OBSERVATIONS = "proprio"
#: Control periods of observations a robot remembers (0.2 s at 50 Hz: the object's slowest swing,
#: ~4 Hz on 0.5 kg, over most of a cycle).
WINDOW = 10
#: The clock reads 1 at this many seconds into an episode (and stays there): the reaches of the
#: ladder last up to ~6 s at the oracle's pace, after which a robot only holds.
CLOCK_S = 8.0
#: The inputs of its episode's first period a robot keeps all episode (rho and phi: where the
#: target lay from where the object started, what the teacher's plan was made from).
START = (0, 1)
#: The motor speed the motor feature reads 0 at, m/s, and the factor that moves it by 1 (the
#: ladder's motors span 0.1 - 2.5 m/s: -1 to 1).
MID_SPEED, SPEED_FACTOR = 0.5, 5.0


def feature_count(window: int = WINDOW) -> int:
    """Numbers in a robot's memory: ``window`` observations and commands, the start, the clock and
    the motor fit (speed, relative error)."""
    return window * (input_count(OBSERVATIONS) + 1) + len(START) + 3


class History:
    """The memory of ``rows`` robots (one row: one robot of one episode): their last ``window``
    observations and commands, their episode's first rho and phi, the time since it started, and
    the fit of their motor to their own readings and commands
    (:class:`~cable_mj.methods.motor_fit.MotorFit`: its no-load speed, and how well the readings
    pin it; the fit keeps what every period of the episode said, the window only the last)."""

    def __init__(self, params: CableParams, rows: int, window: int = WINDOW):
        self.inputs = np.zeros((rows, window, input_count(OBSERVATIONS)), dtype=np.float32)
        self.start_inputs = np.zeros((rows, len(START)), dtype=np.float32)
        self.commands = np.zeros((rows, MAX_DELAY + 1))  # the last ones, volts: what the motor gets, later
        self.periods = np.zeros(rows, dtype=np.int64)
        self.delay = np.zeros(rows, dtype=np.int64)
        self.tick = params.control_period / CLOCK_S
        self.hold, self.v_max = params.hold_voltage, params.max_voltage
        self.motor = MotorFit(np.full(rows, self.v_max))
        self.fresh = np.ones(rows, dtype=bool)  # no observation yet since the episode started

    def start(self, rows, delay) -> None:
        """Forget the past of ``rows``: their episodes start now, with control delays ``delay`` (periods)."""
        self.fresh[rows] = True
        self.commands[rows] = self.hold
        self.periods[rows] = 0
        self.delay[rows] = delay
        self.motor.start(rows)

    def observe(self, inputs: np.ndarray, rows=slice(None)) -> np.ndarray:
        """Take the new observations (R, 7) of ``rows`` (default: every row) and return their memory
        as features (R, F)."""
        rows = np.arange(len(self.periods))[rows]  # indices, whether given as a slice, a mask or indices
        periods = self.periods[rows]
        if inputs.shape != (len(periods), self.inputs.shape[2]):
            raise CableMJError(f"the memory holds {self.inputs[rows].shape[::2]} inputs, got {inputs.shape}")
        fresh = self.fresh[rows]
        # the voltage the last period ran at: the command of ``delay`` periods before it, or the hold
        commands = self.commands[rows]
        applied = commands[np.arange(len(inputs)), -1 - self.delay[rows]]
        self.motor.add(applied[~fresh], inputs[~fresh], rows[~fresh])
        window = self.inputs[rows]
        window[:, :-1] = window[:, 1:]
        window[:, -1] = inputs
        if fresh.any():  # a new episode's window starts full of its first observation
            window[fresh] = inputs[fresh, None]
            started = self.start_inputs[rows]
            started[fresh] = inputs[fresh][:, START]
            self.start_inputs[rows] = started
            self.fresh[rows] = False
        self.inputs[rows] = window
        clock = np.minimum(periods * self.tick, 1.0)
        emf, error = self.motor.emf(rows)
        pinned = np.isfinite(error)
        from cable_mj.physics.kernels import log  # libm's: the same bits on every CPU (numba: lazily)

        speed = np.where(pinned, log(self.v_max / np.where(pinned, emf, 1.0) / MID_SPEED) / math.log(SPEED_FACTOR), 0.0)
        own = np.stack([clock, np.clip(speed, -1.5, 1.5), np.minimum(error, 1.0)], axis=1).astype(np.float32)
        said = ((commands[:, -window.shape[1] :] - self.hold) / self.v_max).astype(np.float32)
        return np.concatenate([window.reshape(len(clock), -1), said, self.start_inputs[rows], own], axis=1)

    def command(self, volts: np.ndarray, rows=slice(None)) -> None:
        """Take the commands (R,) of ``rows``, volts."""
        commands = self.commands[rows]
        commands[:, :-1] = commands[:, 1:]
        commands[:, -1] = volts
        self.commands[rows] = commands
        self.periods[rows] += 1


class MemoryController:
    """One robot's controller with memory: its :class:`History` and the shared network. Stateful: briefed as episodes
    start (:class:`~cable_mj.envs.policy.Briefing`), it forgets those rows' past."""

    def __init__(self, network: NumpyMLP, params: CableParams, name: str, window: int = WINDOW):
        if network.inputs != feature_count(window):
            raise CableMJError(f"the network reads {network.inputs} numbers, its memory gives {feature_count(window)}")
        self.network, self.params, self.name, self.window = network, params, name, window
        self.hold, self.v_max = params.hold_voltage, params.max_voltage
        self.history: History | None = None

    def brief(self, briefing: Briefing) -> None:
        if self.history is None or len(self.history.periods) != briefing.batch:
            self.history = History(self.params, briefing.batch, self.window)
        self.history.start(briefing.rows, briefing.delay)

    def act(self, inputs: np.ndarray, rows=slice(None)) -> np.ndarray:
        """(R, 7) this robot's ``proprio`` inputs in episodes ``rows`` of the briefed batch (default:
        all of them) -> (R,) its voltages."""
        if self.history is None:
            raise CableMJError(f"{self.name} was not briefed: run it with cable_mj.envs.rollout.run_episodes")
        features = self.history.observe(inputs, rows)
        volts = np.clip(self.hold + self.v_max * self.network(features), -self.v_max, self.v_max)
        self.history.command(volts, rows)
        return volts


def team_policy(weights: dict, params: CableParams, name: str) -> DecentralisedPolicy:
    """The one network serving every robot of the team, each with a memory of its own."""
    network = NumpyMLP(weights, feature_count())
    return DecentralisedPolicy(
        [MemoryController(network, params, name) for _ in range(params.n_robots)], "robot", name, OBSERVATIONS
    )
