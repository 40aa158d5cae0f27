"""The decentralised bound with known physics: each robot simulates the whole team in its head.

The oracle (:mod:`cable_mj.methods.oracle.planner`) is centralised because it reads the true
state of every reel. But its plan is made from what every robot knows before the episode (the
layout, the episode's physics, the target and the control delay: :class:`~cable_mj.envs.policy.Briefing`),
and its control law is deterministic. So robot i can run it alone: it keeps a twin of the whole
team (its *mind*, a :class:`~cable_mj.envs.batch.BatchEnv` of its own), computes every robot's
command on the mind's state, drives its own motor with its own command and advances the mind
with all of them. Every other robot does the same from the same briefing, so each mind predicts
what the others do; on the twin, without faults, every mind's state equals the true one to the
bit and the team scores exactly the oracle's numbers (tests/test_bound.py).

What the bound does not see: sensor noise (it does not read its sensors, which on the twin are
exact but redundant), faults (a dead motor or a snapped cable it cannot tell from its mind) and
any physics it is not briefed on. So it measures the cost of decentralisation alone, with the
physics known: where it equals the oracle, a gap between a learned decentralised controller and
the oracle is the learner's, not the price of having no communication. Where the physics is not
known (each episode's mass or motors drawn from a range), each robot measures its own motor and
assumes the rest: the adaptive bound, :mod:`cable_mj.methods.bound.adaptive`, on this mind.
"""

from __future__ import annotations

import numpy as np

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.policy import Briefing, DecentralisedPolicy
from cable_mj.errors import CableMJError
from cable_mj.methods.oracle.planner import Oracle
from cable_mj.physics.params import CableParams


class MindController:
    """Robot ``index``'s controller: the team in its head (see the module docstring)."""

    def __init__(self, params: CableParams, index: int):
        self.params, self.index = params, index
        self.mind: BatchEnv | None = None
        self.oracle = Oracle()

    def brief(self, briefing: Briefing) -> None:
        """Start the briefed rows of the mind at home, under their physics, target and delay (a
        moving target's first point: like the oracle, the bound plans once, to the target at the start)."""
        if self.mind is None or self.mind.batch != briefing.batch:
            if len(briefing.rows) != briefing.batch:
                raise CableMJError("the bound must be briefed on every episode of a batch before its first step")
            self.mind = BatchEnv(self.params, briefing.batch)
        mask = np.zeros(briefing.batch, dtype=bool)
        mask[briefing.rows] = True
        self.mind.reset(briefing.targets, physics=briefing.physics, delay=briefing.delay, mask=mask)

    def act(self, inputs: np.ndarray) -> np.ndarray:
        """(B, 4) this robot's inputs -> (B,) its voltage, the mind's command for it."""
        if self.mind is None:
            raise CableMJError("the bound was not briefed: run it with cable_mj.envs.rollout.run_episodes")
        if len(inputs) != self.mind.batch:
            raise CableMJError(f"the bound was briefed on {self.mind.batch} episodes, got {len(inputs)} input rows")
        volts = self.oracle(self.mind)  # every robot's command, as this robot predicts it
        self.mind.step(volts)
        return volts[:, self.index].copy()


def bound_policy(params: CableParams) -> DecentralisedPolicy:
    """The bound for ``params.n_robots`` robots: one mind per robot, none shared."""
    return DecentralisedPolicy([MindController(params, i) for i in range(params.n_robots)], "world", "bound")
