"""A Stable-Baselines3 ``VecEnv`` over the batched twin: ``num_envs`` teams in one batch, at the
twin's speed, for SB3's algorithms as they are::

    from stable_baselines3 import PPO
    from cable_mj.integrations.sb3 import CableSB3VecEnv

    env = CableSB3VecEnv(256, n_robots=3, reward_scale=500.0)
    model = PPO("MlpPolicy", env).learn(1_000_000)

It follows SB3's conventions as ``DummyVecEnv`` over ``Monitor``-wrapped single envs does, to the
bit for the same seeds (tests/test_integrations_sb3.py): an ended env resets in the same step,
its last observation in ``infos[i]["terminal_observation"]``, ``infos[i]["TimeLimit.truncated"]``
set when the 20 s ran out, and ``infos[i]["episode"]`` (return "r", length "l", wall time "t", and
our scores: success, arrived, cost, arrival_s, rms_error) with ``infos[i]["is_success"]``, which
SB3 logs as ``rollout/success_rate``. ``seed(s)`` seeds env i with ``s + i``, as SB3 does.

SB3's policies read the whole (N, 4) observation of a team: a policy trained on this env is
**centralised** (a team-level network seeing every robot's inputs), to be labelled so wherever
it is scored (docs/own-controller.md)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from cable_mj.envs.gymnasium import CableVectorEnv
from cable_mj.envs.policy import TeamPolicy
from cable_mj.errors import CableMJError


class CableSB3VecEnv(VecEnv):
    """``num_envs`` teams of :class:`cable_mj.envs.gymnasium.CableVectorEnv` (its keywords: task, n_robots,
    frame, targets, reward_scale, any CableParams field) as one SB3 ``VecEnv``.

    ``stagger=True`` starts the teams' first episodes at different times (see :meth:`reset`): with
    every team in step, each rollout sees one phase of an episode only (the first second, then the
    next...), and PPO's updates chase it."""

    def __init__(self, num_envs: int = 1, *, stagger: bool = False, **env_kwargs):
        self.stagger = bool(stagger)
        if "autoreset_mode" in env_kwargs:
            raise CableMJError("autoreset_mode is fixed for SB3 (same-step: SB3 resets an ended env at once)")
        self.envs = CableVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
        super().__init__(self.envs.num_envs, self.envs.single_observation_space, self.envs.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        """Reset every team; with ``stagger``, team i's episode then starts ``k_i`` control periods
        in (uniform over the episode, drawn from the seed), the object held at home meanwhile."""
        seed = self._batch_seed()
        obs, _ = self.envs.reset(seed=seed)
        if self.stagger:
            obs = self._hold_until_staggered(np.random.default_rng(seed))
        self._reset_seeds()
        self._reset_options()
        return obs

    def _hold_until_staggered(self, rng: np.random.Generator) -> np.ndarray:
        """Step one episode at the hold voltage, restarting team i when ``k_i`` periods remain."""
        p = self.envs.params
        periods = p.n_control_steps
        restart_at = periods - rng.integers(0, periods, self.num_envs)  # k_i = 0: the time limit restarts it
        hold = np.full((self.num_envs, p.n_robots), p.hold_voltage)
        for t in range(1, periods + 1):
            obs, *_ = self.envs.step(hold)
            if t < periods and (restart_at == t).any():
                obs, _ = self.envs.reset(options={"reset_mask": restart_at == t})
        return obs

    def _batch_seed(self) -> int | None:
        """The one seed s with env i seeded s + i (what ``VecEnv.seed`` sets), or None."""
        seeds = self._seeds
        if all(s is None for s in seeds):
            return None
        if seeds[0] is None or seeds != [seeds[0] + i for i in range(self.num_envs)]:
            raise CableMJError(f"seeds must be s, s + 1, ... per env (VecEnv.seed(s) sets them), got {seeds}")
        return int(seeds[0])

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float)

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.envs.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [
            {"TimeLimit.truncated": bool(truncated[i] and not terminated[i])} for i in range(self.num_envs)
        ]
        if dones.any():
            episode = info["episode"]
            keys = [k for k in episode if not k.startswith("_")]
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = info["final_obs"][i]
                infos[i]["episode"] = {k: episode[k][i].item() for k in keys}
                infos[i]["is_success"] = bool(episode["success"][i])
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.envs.close()

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The batch's attribute, once per env (every env shares one batched environment)."""
        return [getattr(self.envs, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if self._indices(indices) != list(range(self.num_envs)):
            raise CableMJError("set_attr applies to every env at once: the envs share one batched environment")
        setattr(self.envs, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise CableMJError(
            f"env_method({method_name!r}): the envs are rows of one batched environment, with no per-env methods"
        )

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))


def team_policy(model, n_robots: int, frame: str = "world", name: str = "sb3") -> TeamPolicy:
    """An SB3 model trained on this env as a team policy for :func:`cable_mj.envs.rollout.run_episodes`
    (its deterministic action), labelled centralised: it reads every robot's inputs."""
    return TeamPolicy(lambda inputs: model.predict(inputs, deterministic=True)[0], n_robots, frame, name)
