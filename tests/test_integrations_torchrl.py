"""TorchRL on the twin: the Gymnasium id through TorchRL's own GymEnv, and the batched EnvBase
(agents in TorchRL's layout) passing check_env_specs, resetting ended teams as TorchRL asks, and
stepping as the vector env does. Skipped without the torchrl extra."""

from __future__ import annotations

import numpy as np
import pytest

torchrl = pytest.importorskip("torchrl")

import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from torchrl.envs import GymEnv  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import cable_mj  # noqa: E402,F401  (registers the ids)
from cable_mj.envs.gymnasium import CableVectorEnv  # noqa: E402
from cable_mj.integrations.torchrl import CableTorchRLEnv  # noqa: E402

SHORT = {"episode_s": 0.2, "hold_s": 0.1}  # 10 control steps


def test_gym_env_by_id_passes_check_env_specs():
    env = GymEnv("cable_mj/Reach5-v0", **SHORT)
    check_env_specs(env, seed=0)
    assert env.observation_spec["observation"].shape == (5, 4) and env.action_spec.shape == (5,)


def test_batched_env_passes_check_env_specs_in_the_multi_agent_layout():
    env = CableTorchRLEnv(4, n_robots=3, **SHORT)
    check_env_specs(env, seed=0)
    assert env.batch_size == (4,)
    assert env.full_action_spec["agents", "action"].shape == (4, 3, 1)
    assert env.full_observation_spec["agents", "observation"].shape == (4, 3, 4)
    assert env.full_reward_spec["agents", "reward"].shape == (4, 3, 1)


def test_rollout_resets_ended_teams_and_reports_their_scores():
    env = CableTorchRLEnv(4, **SHORT)
    env.set_seed(0)
    rollout = env.rollout(25, break_when_any_done=False)
    done = rollout["next", "done"].squeeze(-1)
    assert done.sum().item() == 8 and done[:, 9].all() and done[:, 19].all()  # two 10-step episodes each
    assert (rollout["next", "episode", "length"].squeeze(-1)[done] == 10).all()
    assert (rollout["next", "episode", "length"].squeeze(-1)[~done] == 0).all()
    assert torch.isfinite(rollout["next", "episode", "cost"][done]).all()
    assert rollout["next", "truncated"].squeeze(-1)[done].all()


def test_steps_as_the_vector_env_with_the_same_seed():
    """Same seed, same volts: the batched TorchRL env's observations, rewards and episode returns
    are the vector env's (as float32)."""
    n_envs, rng = 3, np.random.default_rng(1)
    ours, reference = CableTorchRLEnv(n_envs, **SHORT), CableVectorEnv(n_envs, autoreset_mode="Disabled", **SHORT)
    ours.set_seed(5)
    td = ours.reset()
    obs, _ = reference.reset(seed=5)
    torch.testing.assert_close(td["agents", "observation"], torch.as_tensor(obs, dtype=torch.float32), rtol=0, atol=0)
    for _ in range(10):
        volts = rng.uniform(-3, 6, size=(n_envs, 3))
        td.set(("agents", "action"), torch.as_tensor(volts, dtype=torch.float32).unsqueeze(-1))
        td = ours.step(td)["next"]
        obs, reward, _, truncated, info = reference.step(volts.astype(np.float32).astype(np.float64))
        torch.testing.assert_close(
            td["agents", "observation"], torch.as_tensor(obs, dtype=torch.float32), rtol=0, atol=0
        )
        torch.testing.assert_close(
            td["agents", "reward"][:, 0, 0], torch.as_tensor(reward, dtype=torch.float32), rtol=0, atol=0
        )
    assert truncated.all()
    torch.testing.assert_close(
        td["episode", "return"][:, 0], torch.as_tensor(info["episode"]["r"], dtype=torch.float32), rtol=0, atol=0
    )


def test_partial_reset_leaves_the_other_teams_running():
    """A ``_reset`` mask resets its team only: the next step is the vector env's after the same
    masked reset (TorchRL's reset zeroes the other rows of what it returns; their state runs on)."""
    ours, reference = CableTorchRLEnv(3, **SHORT), CableVectorEnv(3, autoreset_mode="Disabled", **SHORT)
    ours.set_seed(0)
    td = ours.reset()
    reference.reset(seed=0)
    volts = torch.full((3, 3, 1), 4.0)
    td.set(("agents", "action"), volts)
    ours.step(td)
    reference.step(volts[..., 0].double().numpy())
    mask = torch.tensor([[False], [True], [False]])
    td = ours.reset(TensorDict({"_reset": mask}, batch_size=[3]))
    reference.reset(options={"reset_mask": mask[:, 0].numpy()})
    td.set(("agents", "action"), volts)
    obs, *_ = reference.step(volts[..., 0].double().numpy())
    torch.testing.assert_close(
        ours.step(td)["next", "agents", "observation"], torch.as_tensor(obs, dtype=torch.float32), rtol=0, atol=0
    )


def test_the_proprio_set_widens_each_agents_observation():
    env = CableTorchRLEnv(num_envs=2, n_robots=3, observations="proprio")
    check_env_specs(env)
    assert env.reset()[("agents", "observation")].shape == (2, 3, 7)
