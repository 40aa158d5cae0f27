"""A batched TorchRL environment over the twin: ``num_envs`` teams as one ``EnvBase`` with
``batch_size=[num_envs]``, one agent per robot in TorchRL's multi-agent layout (the VMAS one that
BenchMARL and TorchRL's MARL tutorials read)::

    from cable_mj.integrations.torchrl import CableTorchRLEnv
    from torchrl.envs.utils import check_env_specs

    env = CableTorchRLEnv(num_envs=1024, n_robots=5, frame="robot")
    check_env_specs(env)
    rollout = env.rollout(1000, break_when_any_done=False)   # ended teams reset as TorchRL asks

Keys: ``("agents", "observation")`` (B, N, 4; 7 with ``observations="proprio"``), robot i's own inputs in row i; ``("agents",
"action")`` (B, N, 1) volts; ``("agents", "reward")`` (B, N, 1) the shared team reward (Eqn 3,
times ``reward_scale``); ``"done"``, ``"terminated"`` (a broken cable), ``"truncated"`` (the 20 s
ran out), (B, 1); ``"state"`` (B, 6 + 3N) the centralised state, for critics only; and, set on the
step an episode ends (zero otherwise), ``("episode", k)`` (B, 1) for its return, length and
scores: success, arrived, cost. A policy reading only ``("agents", "observation")`` row i for
robot i is decentralised; one reading the whole team or ``"state"`` is centralised.

For a single team, ``torchrl.envs.GymEnv("cable_mj/Reach5-v0")`` works too (the Gymnasium env);
``GymEnv(..., num_envs=64)`` would run 64 subprocesses, not this batch.
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from cable_mj.envs.gymnasium import CableVectorEnv
from cable_mj.envs.observations import input_count
from cable_mj.errors import CableMJError

#: The per-episode scores under ``"episode"``: name -> torch dtype.
EPISODE_KEYS = {
    "return": torch.float32,
    "length": torch.int64,
    "success": torch.bool,
    "arrived": torch.bool,
    "cost": torch.float32,
}
#: Where each sits in the vector env's ``info["episode"]``.
_INFO_KEYS = {"return": "r", "length": "l", "success": "success", "arrived": "arrived", "cost": "cost"}


class CableTorchRLEnv(EnvBase):
    """``num_envs`` teams of :class:`cable_mj.envs.gymnasium.CableVectorEnv` (its keywords: task, n_robots,
    frame, targets, reward_scale, any CableParams field) as one TorchRL env; see the module docstring."""

    def __init__(self, num_envs: int = 1, *, device: str | torch.device = "cpu", **env_kwargs):
        if "autoreset_mode" in env_kwargs:
            raise CableMJError("autoreset_mode is fixed for TorchRL (disabled: TorchRL resets ended envs itself)")
        self.envs = CableVectorEnv(num_envs, autoreset_mode=AutoresetMode.DISABLED, **env_kwargs)
        super().__init__(device=device, batch_size=torch.Size([self.envs.num_envs]))
        self._seed: int | None = None  # applied at the next reset
        self._make_specs()

    @property
    def n_agents(self) -> int:
        return self.envs.params.n_robots

    @property
    def agent_names(self) -> list[str]:
        """``robot_0`` ...: the agents of the ``"agents"`` group, as PettingZoo's view names them."""
        return [f"robot_{i}" for i in range(self.n_agents)]

    def _make_specs(self) -> None:
        b, n, v = self.envs.num_envs, self.n_agents, self.envs.params.max_voltage
        row = input_count(self.envs.observations)  # 4 inputs, 7 with "proprio"
        agents, team, flag = (b, n), (b,), (b, 1)

        def bools():
            return Categorical(2, shape=flag, dtype=torch.bool, device=self.device)

        self.observation_spec = Composite(
            agents=Composite(
                observation=Bounded(-1.0, 1.0, shape=(b, n, row), dtype=torch.float32, device=self.device), shape=agents
            ),
            state=Unbounded(shape=(b, 6 + 3 * n), dtype=torch.float32, device=self.device),
            episode=Composite(
                {
                    k: bools() if dtype is torch.bool else Unbounded(shape=flag, dtype=dtype, device=self.device)
                    for k, dtype in EPISODE_KEYS.items()
                },
                shape=team,
            ),
            shape=team,
        )
        self.action_spec = Composite(
            agents=Composite(
                action=Bounded(-v, v, shape=(b, n, 1), dtype=torch.float32, device=self.device), shape=agents
            ),
            shape=team,
        )
        self.reward_spec = Composite(
            agents=Composite(reward=Unbounded(shape=(b, n, 1), dtype=torch.float32, device=self.device), shape=agents),
            shape=team,
        )
        self.done_spec = Composite(done=bools(), terminated=bools(), truncated=bools(), shape=team)

    def _tensor(self, values: np.ndarray, dtype=torch.float32) -> torch.Tensor:
        return torch.as_tensor(np.asarray(values), device=self.device).to(dtype)

    def _observation(self, obs: np.ndarray, episode: dict | None) -> dict:
        """The observation leaves: the agents' inputs, the state, the ended episodes' scores."""
        b = self.envs.num_envs
        scores = {
            k: self._tensor(np.zeros(b) if episode is None else episode[_INFO_KEYS[k]], dtype).reshape(b, 1)
            for k, dtype in EPISODE_KEYS.items()
        }
        return {
            "agents": TensorDict({"observation": self._tensor(obs)}, batch_size=(b, self.n_agents), device=self.device),
            "state": self._tensor(self.envs.state()),
            "episode": TensorDict(scores, batch_size=(b,), device=self.device),
        }

    def _reset(self, tensordict=None, **kwargs):
        b = self.envs.num_envs
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(b).cpu().numpy().astype(bool)
        obs, _ = self.envs.reset(seed=self._seed, options=None if mask is None else {"reset_mask": mask})
        self._seed = None
        no = torch.zeros((b, 1), dtype=torch.bool, device=self.device)
        return TensorDict(
            {**self._observation(obs, None), "done": no, "terminated": no.clone(), "truncated": no.clone()},
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict):
        b, n = self.envs.num_envs, self.n_agents
        volts = tensordict.get(("agents", "action")).reshape(b, n).detach().cpu().numpy().astype(np.float64)
        obs, reward, terminated, truncated, info = self.envs.step(volts)
        team_reward = self._tensor(reward).reshape(b, 1, 1).expand(b, n, 1).clone()
        term, trunc = (
            self._tensor(terminated, torch.bool).reshape(b, 1),
            self._tensor(truncated, torch.bool).reshape(b, 1),
        )
        out = self._observation(obs, info.get("episode"))
        out["agents"].set("reward", team_reward)
        return TensorDict(
            {**out, "done": term | trunc, "terminated": term, "truncated": trunc},
            batch_size=self.batch_size,
            device=self.device,
        )

    def _set_seed(self, seed: int | None) -> None:
        """Seed the next reset: team i with ``seed + i``, as the vector env does."""
        self._seed = seed

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.envs.close()
        super().close(raise_if_closed=raise_if_closed)
