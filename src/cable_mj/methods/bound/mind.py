"""The decentralised bound with known physics: each robot simulates the whole team in its head.

The oracle (:mod:`cable_mj.methods.oracle.planner`) is centralised because it reads the true
state of every reel. But its plan is made from what every robot knows before the episode (the
layout, the episode's physics, the target and the control delay: :class:`~cable_mj.envs.policy.Briefing`),
and its control law is deterministic. So robot i can run it alone: it keeps a twin of the whole
team (its *mind*), computes every robot's command on the mind's state, drives its own motor
with its own command and advances the mind with all of them. Every other robot does the same
from the same briefing, so each mind predicts what the others do (the N minds run side by
side, as the blocks of one batched twin: :class:`Minds`, one call per period instead of N).
On the twin, without faults, every mind's state equals the true one to the bit and the team
scores exactly the oracle's numbers (tests/test_bound.py).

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
from cable_mj.envs.policy import Briefing, check_team_inputs
from cable_mj.errors import CableMJError
from cable_mj.methods.oracle.planner import Oracle
from cable_mj.physics.params import CableParams


class Minds:
    """Every robot's mind side by side in one batched twin, so the team's N minds take one call
    per period, not N: block i (rows i B to (i + 1) B - 1 of B episodes) is robot i's twin of
    the team. Each block is briefed alike and stepped with the commands computed on it, and the
    twin's kernels and the oracle compute every row on its own, so the blocks are N separate
    minds: robot i's command is read from block i alone (tests/test_bound.py: no robot's voltage
    moves with another's inputs)."""

    def __init__(self, params: CableParams):
        self.params = params
        self.env: BatchEnv | None = None
        self.batch = 0
        self.oracle = Oracle()

    def brief(self, briefing: Briefing, physics: list[CableParams] | None = None) -> None:
        """Start the briefed rows of every block at home, under their physics, target and delay
        (a moving target's first point: like the oracle, the bound plans once, to the target at
        the start). ``physics``: each block's systems for those rows, block by block (default: the
        briefing's in every block)."""
        n = self.params.n_robots
        if self.env is None or self.batch != briefing.batch:
            if len(briefing.rows) != briefing.batch:
                raise CableMJError("the bound must be briefed on every episode of a batch before its first step")
            self.batch = briefing.batch
            self.env = BatchEnv(self.params, n * briefing.batch)
        mask = np.zeros(n * self.batch, dtype=bool)
        mask[(np.arange(n)[:, None] * self.batch + briefing.rows).ravel()] = True
        self.env.reset(
            np.tile(briefing.targets, (n, 1)),
            physics=list(briefing.physics) * n if physics is None else physics,
            delay=np.tile(briefing.delay, n),
            mask=mask,
        )

    def check(self, inputs: np.ndarray, bound: str) -> None:
        """A one-line error unless the minds were briefed on as many episodes as ``inputs`` has rows."""
        if self.env is None:
            raise CableMJError(f"{bound} was not briefed: run it with cable_mj.envs.rollout.run_episodes")
        if len(inputs) != self.batch:
            raise CableMJError(f"{bound} was briefed on {self.batch} episodes, got {len(inputs)} input rows")

    def step(self) -> np.ndarray:
        """Every block's command for the whole team (N B, N), as that robot predicts it; the
        blocks advance with them."""
        assert self.env is not None, "briefed: check() first"
        volts = self.oracle(self.env)
        self.env.step(volts)
        return volts

    def own(self, volts: np.ndarray) -> np.ndarray:
        """(N B, N) every block's team command -> (N B,) each block's own robot's."""
        n = self.params.n_robots
        return volts.reshape(n, self.batch, n)[np.arange(n), :, np.arange(n)].ravel()


class BoundPolicy:
    """The team of minds: robot i's voltage, (B, N) column i, comes from block i of
    :class:`Minds`, which no robot's inputs reach (the known-physics bound reads none)."""

    frame = "world"
    name = "bound"
    observations = "paper"

    def __init__(self, params: CableParams):
        self.n_robots = params.n_robots
        self.minds = Minds(params)

    def brief(self, briefing: Briefing) -> None:
        self.minds.brief(briefing)

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """(B, N, 4) inputs -> (B, N) voltages."""
        check_team_inputs(inputs, self.n_robots, self.observations)
        self.minds.check(inputs, "the bound")
        return self.minds.own(self.minds.step()).reshape(self.n_robots, -1).T


def bound_policy(params: CableParams) -> BoundPolicy:
    """The bound for ``params.n_robots`` robots: one mind per robot, none read by another."""
    return BoundPolicy(params)
