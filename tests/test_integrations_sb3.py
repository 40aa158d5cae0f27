"""Stable-Baselines3 on the batched twin: the VecEnv behaves as SB3's own DummyVecEnv over
Monitor-wrapped single envs (same seeds, same numbers), SB3's PPO trains on it and logs its
episodes, and the trained model scores through the evaluator. Skipped without the sb3 extra."""

from __future__ import annotations

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan  # noqa: E402

from cable_mj.envs.gymnasium import CableEnv  # noqa: E402
from cable_mj.envs.rollout import run_episodes  # noqa: E402
from cable_mj.errors import CableMJError  # noqa: E402
from cable_mj.integrations.sb3 import CableSB3VecEnv, team_policy  # noqa: E402
from cable_mj.physics.params import CableParams  # noqa: E402

SHORT = {"episode_s": 0.2, "hold_s": 0.1}  # 10 control steps: many episode ends in a few steps


def test_single_env_passes_sb3_check_env():
    check_env(CableEnv(**SHORT), warn=False)


def test_vec_env_matches_dummy_vec_env_over_monitor():
    """Obs, rewards, dones, terminal observations, truncation flags and episode returns/lengths:
    what SB3's reference VecEnv gives for single envs seeded s + i, over two autoresets."""
    n_envs, rng = 3, np.random.default_rng(0)
    ours = CableSB3VecEnv(n_envs, **SHORT)
    reference = DummyVecEnv([lambda: Monitor(CableEnv(**SHORT)) for _ in range(n_envs)])
    ours.seed(7)
    reference.seed(7)
    np.testing.assert_array_equal(ours.reset(), reference.reset())
    ends = 0
    for _ in range(25):
        volts = rng.uniform(-3, 6, size=(n_envs, 3))
        for env in (ours, reference):
            env.step_async(volts)
        (obs, rew, done, infos), (ref_obs, ref_rew, ref_done, ref_infos) = ours.step_wait(), reference.step_wait()
        np.testing.assert_array_equal(obs, ref_obs)
        np.testing.assert_array_equal(rew, ref_rew)
        np.testing.assert_array_equal(done, ref_done)
        for info, ref in zip(infos, ref_infos):
            assert info["TimeLimit.truncated"] == ref["TimeLimit.truncated"]
            assert ("terminal_observation" in info) == ("terminal_observation" in ref)
            if "terminal_observation" in ref:
                ends += 1
                np.testing.assert_array_equal(info["terminal_observation"], ref["terminal_observation"])
                assert info["episode"]["l"] == ref["episode"]["l"]
                assert info["episode"]["r"] == pytest.approx(ref["episode"]["r"], abs=1e-6)  # Monitor rounds to 1e-6
                assert info["is_success"] == ref["success"]
    assert ends == 2 * n_envs


def test_sb3_ppo_trains_and_logs_episodes():
    env = VecCheckNan(CableSB3VecEnv(4, reward_scale=500.0, **SHORT), raise_exception=True)
    model = sb3.PPO("MlpPolicy", env, n_steps=10, batch_size=20, n_epochs=1, seed=0, device="cpu")
    model.learn(80)
    assert model.num_timesteps == 80
    assert len(model.ep_info_buffer) == 8 and all(ep["l"] == 10 for ep in model.ep_info_buffer)
    assert len(model.ep_success_buffer) == 8
    params = CableParams(n_robots=3).with_episode(0.2)
    policy = team_policy(model, 3)
    assert policy.label == "centralised"
    episodes = run_episodes(params, policy, [[0.05, 0.0], [0.0, 0.05]])
    assert episodes.cost.shape == (2,) and np.isfinite(episodes.cost).all()


def test_seeds_must_follow_sb3s_seed_plus_index():
    env = CableSB3VecEnv(2, **SHORT)
    env._seeds = [3, 9]
    with pytest.raises(CableMJError, match="seeds must be"):
        env.reset()


def test_per_env_methods_are_refused_in_one_line():
    env = CableSB3VecEnv(2, **SHORT)
    with pytest.raises(CableMJError, match="env_method"):
        env.env_method("render")
    with pytest.raises(CableMJError, match="autoreset_mode"):
        CableSB3VecEnv(2, autoreset_mode="NextStep")
    assert env.get_attr("num_envs") == [2, 2] and env.env_is_wrapped(object) == [False, False]


def test_stagger_starts_the_teams_at_drawn_times_of_an_episode():
    env = CableSB3VecEnv(64, stagger=True, **SHORT)
    env.seed(0)
    env.reset()
    elapsed = env.envs._teams.batch.steps.copy()
    assert elapsed.min() >= 0 and elapsed.max() < 10 and len(set(elapsed.tolist())) > 5
    env.seed(0)
    env.reset()
    np.testing.assert_array_equal(env.envs._teams.batch.steps, elapsed)  # drawn from the seed
