"""Multi-agent views: one agent per robot, each seeing only its own four inputs.

* :class:`MultiAgentVectorEnv` — the batched view MARL trainers want (VMAS / BenchMARL style):
  B teams of N agents in one batch, observations (B, N, 4), per-agent rewards (B, N) (the team's
  Eqn 3 reward, shared), and a centralised :meth:`~MultiAgentVectorEnv.state` (B, 6 + 3N) for
  critics. It is :class:`cable_mj.envs.gymnasium.CableVectorEnv` (same ids, same autoreset) seen per agent::

      from cable_mj.envs.marl import MultiAgentVectorEnv
      env = MultiAgentVectorEnv(num_envs=1024, n_robots=5, frame="robot")
      obs, _ = env.reset(seed=0)                       # (1024, 5, 4): row [b, i] is robot i's own
      for _ in range(1000):
          critic_input = env.state()                   # (1024, 21): everything, for a critic only
          volts = my_policy(obs)                       # (1024, 5): each robot from its own row
          obs, rewards, terminated, truncated, info = env.step(volts)
          # rewards (1024, 5): the shared team reward per agent; done envs autoreset next step
      env.close()

* :func:`parallel_env` — a PettingZoo ``ParallelEnv`` of one team (agents ``robot_0`` ...),
  actions Box(-12, 12, (1,)) per agent, on the same batched environment (a team of one).

No agent is handed another's inputs or actions: communication is impossible by construction.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from cable_mj.envs.gymnasium import CableEnv, CableVectorEnv
from cable_mj.envs.observations import input_count
from cable_mj.errors import CableMJError


class MultiAgentVectorEnv(CableVectorEnv):
    """B teams, N agents each; see the module docstring."""

    @property
    def agents(self) -> list[str]:
        return [f"robot_{i}" for i in range(self.params.n_robots)]

    def step(self, actions):
        obs, reward, terminated, truncated, info = super().step(actions)
        return obs, np.repeat(reward[:, None], self.params.n_robots, axis=1), terminated, truncated, info

    def agent_observation_space(self) -> gymnasium.spaces.Box:
        return gymnasium.spaces.Box(-1.0, 1.0, (input_count(self.observations),), dtype=np.float64)

    def agent_action_space(self) -> gymnasium.spaces.Box:
        v = self.params.max_voltage
        return gymnasium.spaces.Box(-v, v, (1,), dtype=np.float64)


class CableParallelEnv(ParallelEnv):
    """One team in PettingZoo's parallel API; see the module docstring."""

    metadata = {"name": "cable_reach_v0", "render_modes": ["rgb_array"]}

    def __init__(self, n_robots: int = 3, frame: str = "world", **kwargs):
        self.team = CableEnv(n_robots=n_robots, frame=frame, **kwargs)
        self.render_mode = self.team.render_mode
        self.possible_agents = [f"robot_{i}" for i in range(self.team.params.n_robots)]
        self.agents: list[str] = []
        v = self.team.params.max_voltage
        row = (input_count(self.team.observations),)
        self.observation_spaces = {
            a: gymnasium.spaces.Box(-1.0, 1.0, row, dtype=np.float64) for a in self.possible_agents
        }
        self.action_spaces = {a: gymnasium.spaces.Box(-v, v, (1,), dtype=np.float64) for a in self.possible_agents}

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def state(self) -> np.ndarray:
        """The centralised state (6 + 3N,), for a critic."""
        return self.team.state()[0]

    def reset(self, seed=None, options=None):
        obs, _ = self.team.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return {a: row.copy() for a, row in zip(self.agents, obs)}, {a: {} for a in self.agents}

    def step(self, actions):
        if not self.agents:
            raise CableMJError("no live agents (before reset, or after the episode ended): call reset() first")
        if not isinstance(actions, dict):
            raise CableMJError(f"actions must be a dict of agent -> voltage, got {type(actions).__name__}")
        missing, unknown = set(self.agents) - set(actions), set(actions) - set(self.agents)
        if missing:
            raise CableMJError(f"no action for {sorted(missing)}; every live robot must act each step")
        if unknown:
            raise CableMJError(
                f"actions for unknown agents {sorted(map(str, unknown))[:8]}; the agents are "
                f"{self.agents[0]}..{self.agents[-1]}"
            )
        volts = [np.asarray(actions[a]) for a in self.possible_agents]
        for agent, volt in zip(self.possible_agents, volts):
            if volt.size != 1 or volt.ndim > 1:
                raise CableMJError(f"the action of {agent} must be one voltage (shape (1,)), got shape {volt.shape}")
        volts = np.array([v.reshape(-1)[0] for v in volts])
        obs, reward, terminated, truncated, info = self.team.step(volts)
        agents = self.agents
        self.agents = [] if terminated or truncated else agents
        return (
            {a: row.copy() for a, row in zip(agents, obs)},
            {a: reward for a in agents},
            {a: terminated for a in agents},
            {a: truncated for a in agents},
            {a: dict(info) for a in agents},
        )

    def render(self):
        return self.team.render()

    def close(self):
        self.team.close()


def parallel_env(n_robots: int = 3, frame: str = "world", **kwargs) -> CableParallelEnv:
    """PettingZoo ``ParallelEnv``, one agent per robot (PettingZoo's ``parallel_env`` convention);
    takes :class:`cable_mj.envs.gymnasium.CableEnv`'s keywords (targets, backend, CableParams fields)."""
    return CableParallelEnv(n_robots=n_robots, frame=frame, **kwargs)
