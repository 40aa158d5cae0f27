"""Multi-agent and single-agent RL interfaces over the dm_control ``reach`` task.

* :func:`parallel_env` — a PettingZoo ``ParallelEnv``: one agent per robot (``robot_0`` ...),
  each observing only its own four SPEC §3 inputs (row i of the task's ``robots`` observation,
  or ``robots_local`` with ``frame="robot"``) and commanding its own voltage, Box(-12, 12, (1,)).
  The reward is the team's (Eqn 3), shared by every agent; a cable break terminates, the
  20 s limit truncates. No agent sees another's inputs or actions: no communication.
* :func:`gym_env` — a Gymnasium ``Env`` of the whole team: observation the (N*4,) inputs of
  all robots, action the (N,) voltages.

Both take the ``cable`` domain's task options (``n_robots``, ``robot_positions``, ``targets``,
``time_limit``, CableParams fields); ``reset(seed=s)`` rebuilds the task with ``random=s`` so
seeded episodes repeat exactly.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from cable_mj.errors import CableMJError
from cable_mj.observations import FRAMES
from cable_mj.suite import cable

#: the task's observation key for each input frame.
OBS_KEY = {"world": "robots", "robot": "robots_local"}


class _Team:
    """The dm_control environment behind both wrappers: seeded rebuilds and the end-of-episode flags."""

    def __init__(self, frame: str, task_kwargs: dict):
        if frame not in FRAMES:
            raise CableMJError(f"unknown input frame {frame!r}; expected one of {FRAMES}")
        self.key = OBS_KEY[frame]
        self.task_kwargs = task_kwargs
        self.env = cable.reach(**task_kwargs)
        self.params = self.env.task.params
        self.max_voltage = self.params.max_voltage

    def reset(self, seed: int | None):
        if seed is not None:
            self.env = cable.reach(**self.task_kwargs, random=seed)
        return self.env.reset()

    def inputs(self, timestep) -> np.ndarray:
        """(N, 4) scaled inputs of every robot."""
        return timestep.observation[self.key]

    @staticmethod
    def ended(timestep) -> tuple[bool, bool]:
        """(terminated, truncated): discount 0 means a cable broke; any other last step is the time limit."""
        return timestep.last() and timestep.discount == 0.0, timestep.last() and timestep.discount != 0.0

    def info(self) -> dict:
        physics = self.env.physics
        return {"object_position": physics.object_position(), "target": physics.target(),
                "break_time": physics.break_time()}


def _input_box() -> gymnasium.spaces.Box:
    return gymnasium.spaces.Box(-1.0, 1.0, (4,), dtype=np.float64)


class CableParallelEnv(ParallelEnv):
    """One PettingZoo agent per robot; see the module docstring."""

    metadata = {"name": "cable_reach_v0", "render_modes": []}

    def __init__(self, frame: str = "world", **task_kwargs):
        self._team = _Team(frame, task_kwargs)
        n = self._team.params.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents = []
        v = self._team.max_voltage
        self.observation_spaces = {a: _input_box() for a in self.possible_agents}
        self.action_spaces = {a: gymnasium.spaces.Box(-v, v, (1,), dtype=np.float64) for a in self.possible_agents}

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def _split(self, timestep) -> dict:
        """Robot i's own row of the inputs, and nothing else."""
        return {a: row.copy() for a, row in zip(self.possible_agents, self._team.inputs(timestep))}

    def reset(self, seed=None, options=None):
        timestep = self._team.reset(seed)
        self.agents = list(self.possible_agents)
        return self._split(timestep), {a: {} for a in self.agents}

    def step(self, actions):
        missing = set(self.agents) - set(actions)
        if missing:
            raise CableMJError(f"no action for {sorted(missing)}; every live robot must act each step")
        volts = np.array([np.asarray(actions[a], dtype=float).reshape(-1)[0] for a in self.possible_agents])
        timestep = self._team.env.step(volts)
        terminated, truncated = self._team.ended(timestep)
        agents = self.agents
        self.agents = [] if timestep.last() else agents
        info = self._team.info()
        return (self._split(timestep), {a: timestep.reward for a in agents}, {a: terminated for a in agents},
                {a: truncated for a in agents}, {a: dict(info) for a in agents})


class CableTeamEnv(gymnasium.Env):
    """The whole team as one Gymnasium agent; see the module docstring."""

    metadata = {"render_modes": []}

    def __init__(self, frame: str = "world", **task_kwargs):
        self._team = _Team(frame, task_kwargs)
        n, v = self._team.params.n_robots, self._team.max_voltage
        self.observation_space = gymnasium.spaces.Box(-1.0, 1.0, (n * 4,), dtype=np.float64)
        self.action_space = gymnasium.spaces.Box(-v, v, (n,), dtype=np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        timestep = self._team.reset(seed)
        return self._team.inputs(timestep).ravel(), self._team.info()

    def step(self, action):
        timestep = self._team.env.step(action)
        terminated, truncated = self._team.ended(timestep)
        return self._team.inputs(timestep).ravel(), float(timestep.reward), terminated, truncated, self._team.info()


def parallel_env(n_robots: int = 3, frame: str = "world", **task_kwargs) -> CableParallelEnv:
    """PettingZoo ``ParallelEnv``, one agent per robot (PettingZoo's ``parallel_env`` convention)."""
    return CableParallelEnv(frame=frame, n_robots=n_robots, **task_kwargs)


def gym_env(n_robots: int = 3, frame: str = "world", **task_kwargs) -> CableTeamEnv:
    """Gymnasium ``Env`` of the whole team."""
    return CableTeamEnv(frame=frame, n_robots=n_robots, **task_kwargs)
