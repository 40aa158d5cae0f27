"""The adaptive decentralised bound: the physics unknown, each robot measures its motor itself.

The known-physics bound (:mod:`cable_mj.methods.bound.mind`) is briefed on every episode's mass,
motors and cables. This one is told only what no level of the ladder draws (the layout, the
target, the control delay, the rest of the system) and takes the drawn three from
``reach-random``'s ranges: the oracle's control law holds its target with the object's mass and
the cables' stiffness well off (a motor at rest is a tension source, whatever the mass), so the
robot assumes the middle of those ranges; it does not hold it with the motor speed a few percent
off (a slow motor creeps to its tension over tens of seconds), so the robot measures that.

Each robot reads its own reel speed and motor current (the ``proprio`` observation set) while
the team moves on the plan for the fastest motor of the range (the gentlest voltages), and
fits its motor's back-EMF constant K to them (:class:`~cable_mj.methods.motor_fit.MotorFit`). It
settles as soon as the readings pin K to :data:`PRECISION` (from its sensors' stated noise), at
the latest after :data:`MAX_PROBE_PERIODS`. Every motor of an episode is the same model, so
every robot measures nearly the same K without a word. It then runs the known-physics bound's
mind under that motor speed: the team's commands so far replayed in its head, the oracle's plan
for that episode made again from home with its clock starting now (unless the motor is the
fastest, whose plan the team is already on).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cable_mj.envs.policy import Briefing, check_team_inputs
from cable_mj.envs.tasks import get_task
from cable_mj.errors import CableMJError
from cable_mj.methods.bound.mind import Minds
from cable_mj.methods.motor_fit import MotorFit
from cable_mj.physics.params import CableParams

#: The ranges the robot does not know its episode's value in (every level lies inside them).
RANGES = {name: (low, high) for name, low, high in get_task("reach-random").ranges}
#: Relative standard error of K at which a robot settles on its motor (the oracle's law wants the
#: motor speed within a few percent).
PRECISION = 0.02
#: Control periods of readings after which a robot settles on its motor whatever the precision.
MAX_PROBE_PERIODS = 100
#: A robot looks whether its readings pin its motor every this many periods (each look that
#: settles an episode replays the team's commands and plans again).
SETTLE_EVERY = 5


def assumed(physics: CableParams, noload_speed: float) -> CableParams:
    """The system a robot assumes: its briefing's, with the middle of the mass and stiffness
    ranges (log-uniform mass: the geometric middle) and ``noload_speed``."""
    return physics.replace(
        mass=float(np.sqrt(np.prod(RANGES["mass"]))),
        stiffness=float(np.mean(RANGES["stiffness"])),
        noload_speed=float(noload_speed),
    )


class AdaptivePolicy:
    """The team of adaptive minds (:class:`~cable_mj.methods.bound.mind.Minds`, block i robot
    i's): block i's fit reads robot i's own readings alone, and robot i's voltage, (B, N) column
    i, comes from block i. Every array below has a row per (robot, episode), block by block."""

    frame = "world"
    name = "bound-adaptive"
    observations = "proprio"

    def __init__(self, params: CableParams):
        self.params, self.n_robots = params, params.n_robots
        self.minds = Minds(params)

    def brief(self, briefing: Briefing) -> None:
        if len(briefing.rows) != briefing.batch:
            raise CableMJError("the adaptive bound is briefed on whole batches (it measures its motor per episode)")
        self.briefing = briefing
        self.systems: dict[tuple[int, float], CableParams] = {}
        fastest = RANGES["noload_speed"][1]
        self.minds.brief(dataclasses.replace(briefing, physics=[self._assumed(p, fastest) for p in briefing.physics]))
        n = self.n_robots
        self.hold = np.tile([p.hold_voltage for p in briefing.physics], n)
        self.v_max = np.tile([p.max_voltage for p in briefing.physics], n)
        self.delay = np.tile(briefing.delay, n)
        self.own: list[np.ndarray] = []  # each robot's commands, period by period
        self.team: list[np.ndarray] = []  # the team's, as each robot predicted them
        self.fit = MotorFit(self.v_max)
        self.speed = np.full(n * briefing.batch, np.nan)  # the motor speed settled on (NaN: still measuring)

    def _assumed(self, physics: CableParams, noload_speed: float) -> CableParams:
        """:func:`assumed`, made once per system and motor speed (a briefing's rows share their systems)."""
        key = (id(physics), float(noload_speed))
        if key not in self.systems:
            self.systems[key] = assumed(physics, noload_speed)
        return self.systems[key]

    def _applied(self, period: int) -> np.ndarray:
        """The voltage each robot's motor got in ``period``: its command of ``delay`` periods before, or the hold."""
        issued = period - self.delay
        own = np.array(self.own)
        return np.where(issued >= 0, own[np.maximum(issued, 0), np.arange(len(issued))], self.hold)

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """(B, N, 7) the robots' ``proprio`` inputs -> (B, N) voltages, robot i's from its own inputs alone."""
        check_team_inputs(inputs, self.n_robots, self.observations)
        self.minds.check(inputs, "the adaptive bound")
        k = len(self.own)
        measuring = np.isnan(self.speed)
        if k > 0 and measuring.any():  # the readings after period k - 1, robot i's in block i
            own_inputs = inputs.transpose(1, 0, 2).reshape(len(measuring), -1)
            self.fit.add(self._applied(k - 1)[measuring], own_inputs[measuring], measuring)
            if k % SETTLE_EVERY == 0:
                self._settle(measuring, k)
        volts = self.minds.step()
        self.team.append(volts)
        self.own.append(self.minds.own(volts))
        return self.own[-1].reshape(self.n_robots, -1).T

    def _settle(self, measuring: np.ndarray, k: int) -> None:
        """Settle the episodes whose K the readings pin down (or that measured long enough):
        replay the team's commands under the measured motors, plan those episodes again from now.
        Every block is briefed and replayed again, so its state is what it was to the bit but where
        the motor moved (the twin is deterministic)."""
        low, high = RANGES["noload_speed"]
        emf, error = self.fit.emf()
        done = measuring & (
            (error < PRECISION) | (k >= MAX_PROBE_PERIODS)
        )  # inf: no motion measured, the slowest motor
        if not done.any():
            return
        self.speed[done] = np.clip(np.where(emf[done] > 0, self.v_max[done] / emf[done], high), low, high)
        b = self.briefing
        speeds = np.where(np.isnan(self.speed), high, self.speed).reshape(self.n_robots, -1)
        self.minds.brief(b, [self._assumed(p, s) for block in speeds for p, s in zip(b.physics, block)])
        mind = self.minds.env
        assert mind is not None  # briefed
        for volts in self.team:  # the oracle keeps the plans of the episodes not settled now
            mind.step(volts)
        moved = done & (np.abs(self.speed / high - 1.0) > PRECISION)  # the fastest motor: the plan it moves on stands
        if moved.any():
            self.minds.oracle.replan(mind, np.flatnonzero(moved), k * self.params.control_period)


def adaptive_policy(params: CableParams) -> AdaptivePolicy:
    """The adaptive bound for ``params.n_robots`` robots (the ``proprio`` observation set)."""
    return AdaptivePolicy(params)
