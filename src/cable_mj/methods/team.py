"""Mixed teams: robot i runs the controller of method c_i (issue 23).

Every method's policy is a :class:`~cable_mj.envs.policy.DecentralisedPolicy` whose robot i reads
row i of the inputs only, so any method can sit beside any other: a mixed team takes robot i's
controller from method c_i's policy for the same team size and hands it row i, in that
method's own input frame. A team of one method spelled out robot by robot runs that method's
own controllers on the same rows: it scores exactly what the method does.

:class:`MixedTeam` also takes one team per episode (an (B, N) assignment), so a batch can hold
every pair of methods at once (the scorecard's mixed-team matrix, :mod:`cable_mj.reports.faults`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cable_mj import methods
from cable_mj.envs.observations import input_count
from cable_mj.errors import CableMJError
from cable_mj.methods import load_policy
from cable_mj.physics.params import CableParams


class MixedTeam:
    """Robot i of episode b runs ``policies[assignment[b, i]].controllers[i]`` on its own inputs
    row; ``assignment`` is (N,) (one team for every episode) or (B, N)."""

    def __init__(self, policies: list, assignment, name: str = "team"):
        self.policies, self.name = list(policies), name
        self.assignment = np.asarray(assignment, dtype=np.int64)
        for policy in self.policies:
            if getattr(policy, "centralised", False) or not hasattr(policy, "controllers"):
                raise CableMJError(
                    f"a team member must be a decentralised policy, not {getattr(policy, 'name', policy)!r}"
                )
        n = self.policies[0].n_robots
        if (
            any(p.n_robots != n for p in self.policies)
            or self.assignment.shape[-1:] != (n,)
            or self.assignment.ndim > 2
            or not (0 <= self.assignment).all()
            or not (self.assignment < len(self.policies)).all()
        ):
            raise CableMJError(f"a team assigns one of its {len(self.policies)} policies to each of {n} robots")
        self.n_robots = n
        # the team reads the widest set its members do (each set starts with the narrower ones'
        # inputs: cable_mj.envs.observations), every member the first inputs of it that are its own
        self.widths = [input_count(getattr(p, "observations", "paper")) for p in self.policies]
        self.observations = getattr(self.policies[int(np.argmax(self.widths))], "observations", "paper")
        frames = np.array([p.frame for p in self.policies], dtype=object)[self.assignment]
        self.frame = frames[(0,) * frames.ndim] if (frames == frames.reshape(-1)[0]).all() else frames
        # robot i's (member, rows) pairs: every row if one team plays every episode, else the
        # indices of the episodes where the member plays robot i (found once, not every period)
        self.groups = [
            [(int(column), slice(None))]
            if column.ndim == 0
            else [(int(k), np.flatnonzero(column == k)) for k in np.unique(column)]
            for column in (self.assignment[..., i] for i in range(n))
        ]

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """(B, N, K) -> (B, N): each robot's voltage from its own controller and row only."""
        if inputs.ndim != 3 or inputs.shape[1] != self.n_robots or inputs.shape[2] != input_count(self.observations):
            raise CableMJError(f"team for {self.n_robots} robots got inputs of shape {inputs.shape}")
        if self.assignment.ndim == 2 and len(inputs) != len(self.assignment):
            raise CableMJError(f"team of {len(self.assignment)} episodes got {len(inputs)} input rows")
        out = np.empty(inputs.shape[:2])
        for i, groups in enumerate(self.groups):
            for k, rows in groups:
                controller = self.policies[k].controllers[i]
                own = np.ascontiguousarray(inputs[rows, i, : self.widths[k]])
                # a controller with memory (``brief``) is told which of its briefed episodes these are
                out[rows, i] = controller.act(own, rows) if hasattr(controller, "brief") else controller.act(own)
        return out

    def brief(self, briefing) -> None:
        """Hand the briefing to every member that takes one (:meth:`DecentralisedPolicy.brief`)."""
        for policy in self.policies:
            if hasattr(policy, "brief"):
                policy.brief(briefing)


def parse_team(spec: str, n_robots: int) -> list[tuple[str, Path | None]]:
    """``--team gfs,ppo:controllers/ppo5.json,...``: one ``METHOD`` or ``METHOD:FILE`` per robot."""
    members = []
    for entry in spec.split(","):
        method, _, path = entry.strip().partition(":")
        decentralised = methods.names(kind=methods.DECENTRALISED, reference=False)
        if method not in decentralised:
            raise CableMJError(
                f"--team: unknown, centralised or reference method {method!r}; expected one of {decentralised}"
            )
        members.append((method, Path(path) if path else None))
    if len(members) != n_robots:
        raise CableMJError(f"--team names {len(members)} robots' controllers, the team has {n_robots}")
    return members


def team_policy(members: list[tuple[str, Path | None]], params: CableParams, task: str = "reach") -> MixedTeam:
    """The mixed team of ``members`` (method, file or None: the shipped one for ``task``), each
    distinct controller loaded once."""
    distinct = list(dict.fromkeys(members))
    policies = [load_policy(method, params, path, task) for method, path in distinct]
    name = ",".join(m if p is None else f"{m}:{p}" for m, p in members)
    return MixedTeam(policies, [distinct.index(m) for m in members], name=name)
