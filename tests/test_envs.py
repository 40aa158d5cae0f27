"""Gymnasium: the registered ids, the single env's API check, and the vector env: same
trajectories as single envs, autoreset semantics, partial resets, seeds."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import cable_mj  # noqa: F401  (registers the ids)
from cable_mj.errors import CableMJError

SHORT = {"episode_s": 0.4, "hold_s": 0.2}  # 20 control steps: the checks see many episode ends


def test_ids_are_registered_with_both_entry_points():
    for env_id in ("cable_mj/Reach-v0", "cable_mj/Reach3-v0", "cable_mj/Reach5-v0"):
        spec = gymnasium.spec(env_id)
        assert spec.entry_point and spec.vector_entry_point


@pytest.mark.parametrize("frame", ["world", "robot"])
def test_single_env_passes_gymnasium_checker(frame):
    env = gymnasium.make("cable_mj/Reach3-v0", frame=frame, render_mode="rgb_array", width=64, height=48, **SHORT)
    check_env(env.unwrapped)
    env.reset(seed=0)
    frame_rgb = env.render()
    assert frame_rgb.shape == (48, 64, 3) and frame_rgb.std() > 5
    env.close()


def test_make_vec_gives_the_batched_twin():
    envs = gymnasium.make_vec("cable_mj/Reach5-v0", num_envs=64, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, gymnasium.vector.VectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (64, 5, 4) and envs.action_space.shape == (64, 5)
    obs, reward, terminated, truncated, _ = envs.step(np.full((64, 5), 1.9))
    assert reward.shape == terminated.shape == truncated.shape == (64,)
    envs.close()


def test_vector_env_steps_exactly_as_single_envs():
    """Env i of a vector env seeded s is a single env seeded s + i, to the bit, across an autoreset."""
    n_envs, seed, rng = 4, 11, np.random.default_rng(0)
    envs = gymnasium.make_vec("cable_mj/Reach3-v0", num_envs=n_envs, vectorization_mode="vector_entry_point", **SHORT)
    singles = [gymnasium.make("cable_mj/Reach3-v0", **SHORT) for _ in range(n_envs)]
    obs, _ = envs.reset(seed=seed)
    single_obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, single_obs)
    pending, resets = np.zeros(n_envs, bool), 0
    for _ in range(45):  # two episodes of 20 steps and the next-step resets
        volts = rng.uniform(-3, 6, size=(n_envs, 3))
        obs, reward, terminated, truncated, _ = envs.step(volts)
        for i, env in enumerate(singles):
            if pending[i]:
                expected, r, te, tr = env.reset()[0], 0.0, False, False
            else:
                expected, r, te, tr, _ = env.step(volts[i])
            np.testing.assert_array_equal(obs[i], expected)
            assert (reward[i], terminated[i], truncated[i]) == (r, te, tr)
        resets += pending.sum()
        pending = terminated | truncated
    assert resets == 2 * n_envs  # both next-step resets were compared too


def test_next_step_autoreset_and_episode_info():
    envs = gymnasium.make_vec("cable_mj/Reach3-v0", num_envs=3, vectorization_mode="vector_entry_point", **SHORT)
    envs.reset(seed=0)
    for _ in range(19):
        _, _, terminated, truncated, info = envs.step(np.full((3, 3), 1.9))
        assert not (terminated | truncated).any()
    _, _, terminated, truncated, info = envs.step(np.full((3, 3), 1.9))
    assert truncated.all() and not terminated.any()
    assert info["_episode"].all() and np.all(info["episode"]["l"] == 20)
    np.testing.assert_array_equal(info["episode"]["success"], False)  # 0.4 s episodes cannot hold 1 s
    obs, reward, terminated, truncated, _ = envs.step(np.full((3, 3), 12.0))  # the reset step: actions ignored
    assert np.all(reward == 0.0) and not (terminated | truncated).any()
    np.testing.assert_array_equal(obs[:, :, 2:], 0.0)  # at rest at home again


def test_same_step_autoreset_returns_final_observation():
    envs = gymnasium.make_vec(
        "cable_mj/Reach3-v0", num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode="SameStep", **SHORT
    )
    envs.reset(seed=0)
    for _ in range(20):
        obs, _, _, truncated, info = envs.step(np.full((2, 3), 1.9))
    assert truncated.all() and info["_final_obs"].all()
    assert not np.array_equal(info["final_obs"], obs)
    np.testing.assert_array_equal(obs[:, :, 2:], 0.0)


def test_reset_mask_resets_only_those_envs_and_seed_repeats():
    envs = gymnasium.make_vec(
        "cable_mj/Reach3-v0", num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode="Disabled"
    )
    first, _ = envs.reset(seed=5)
    moved, *_ = envs.step(np.full((3, 3), 6.0))
    again, _ = envs.reset(options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_array_equal(again[1:], moved[1:])
    assert not np.array_equal(again[0], moved[0])
    np.testing.assert_array_equal(envs.reset(seed=5)[0], first)
    with pytest.raises(CableMJError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.array([1, 0, 0])})


def test_break_terminates():
    env = gymnasium.make("cable_mj/Reach3-v0", targets=[[0.0, 0.05]])
    env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.full(3, 12.0))
    assert terminated and not truncated and not info["success"]


def test_bad_options_are_one_line_errors():
    with pytest.raises(CableMJError, match="bad cable environment option"):
        gymnasium.make("cable_mj/Reach3-v0", colour="red")
    with pytest.raises(CableMJError, match="unknown input frame"):
        gymnasium.make("cable_mj/Reach3-v0", frame="polar")
    with pytest.raises(CableMJError, match="autoreset_mode"):
        gymnasium.make_vec(
            "cable_mj/Reach3-v0", num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode="sometimes"
        )


def test_unknown_keyword_is_also_the_type_error_python_raises():
    """Wrappers that probe for an optional keyword (TorchRL's GymEnv passes ``frameskip``) retry on
    a TypeError; ours is one, and still a one-line CableMJError."""
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'") as caught:
        gymnasium.make("cable_mj/Reach3-v0", frameskip=1)
    assert isinstance(caught.value, CableMJError)


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_episode_info_has_the_shape_of_record_episode_statistics_over_sync_vector_env(mode):
    """Stock scripts read what Gymnasium's RecordEpisodeStatistics + SyncVectorEnv give: the same
    keys, masks and nesting (``final_info`` in same-step mode), the same returns and lengths."""
    from gymnasium.vector import SyncVectorEnv
    from gymnasium.wrappers import RecordEpisodeStatistics

    ours = gymnasium.make_vec(
        "cable_mj/Reach3-v0", num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode=mode, **SHORT
    )
    reference = SyncVectorEnv(
        [lambda: RecordEpisodeStatistics(gymnasium.make("cable_mj/Reach3-v0", **SHORT))] * 2, autoreset_mode=mode
    )
    ours.reset(seed=3)
    reference.reset(seed=3)
    for _ in range(20):
        volts = np.full((2, 3), 2.5)
        info, ref = ours.step(volts)[-1], reference.step(volts)[-1]
    if mode == AutoresetMode.SAME_STEP:
        assert info["_final_info"].all() and ref["_final_info"].all()
        info, ref = info["final_info"], ref["final_info"]
    assert set(ref["episode"]) <= set(info["episode"])
    for key in ("_r", "_l", "_t"):
        np.testing.assert_array_equal(info["episode"][key], ref["episode"][key])
    np.testing.assert_array_equal(info["_episode"], ref["_episode"])
    np.testing.assert_array_equal(info["episode"]["l"], ref["episode"]["l"])
    np.testing.assert_allclose(info["episode"]["r"], ref["episode"]["r"], rtol=0, atol=1e-12)


def test_reward_scale_multiplies_rewards_and_returns():
    plain, scaled = (
        gymnasium.make_vec(
            "cable_mj/Reach3-v0", num_envs=2, vectorization_mode="vector_entry_point", reward_scale=scale, **SHORT
        )
        for scale in (1.0, 500.0)
    )
    plain.reset(seed=1)
    scaled.reset(seed=1)
    for _ in range(20):
        _, r1, *_, info1 = plain.step(np.full((2, 3), 3.0))
        _, r500, *_, info500 = scaled.step(np.full((2, 3), 3.0))
        np.testing.assert_allclose(r500, 500.0 * r1, rtol=1e-12)
    np.testing.assert_allclose(info500["episode"]["r"], 500.0 * info1["episode"]["r"], rtol=1e-12)
    np.testing.assert_array_equal(info500["episode"]["cost"], info1["episode"]["cost"])  # scores unchanged
    for bad in (0.0, -1.0, float("nan"), True, "big"):
        with pytest.raises(CableMJError, match="reward_scale"):
            gymnasium.make("cable_mj/Reach3-v0", reward_scale=bad)


def test_the_proprio_set_is_offered_by_every_gymnasium_view():
    """``observations="proprio"``: each robot's row has its own reel and current after the four
    inputs, in the single env, the vector env and the multi-agent views alike."""
    from cable_mj.envs.marl import MultiAgentVectorEnv, parallel_env

    env = gymnasium.make("cable_mj/ReachRandom5-v0", observations="proprio")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == obs.shape == (5, 7) and env.observation_space.contains(obs)
    envs = gymnasium.make_vec(
        "cable_mj/Reach3-v0", num_envs=4, vectorization_mode="vector_entry_point", observations="proprio"
    )
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (4, 3, 7)
    obs, *_ = envs.step(np.full((4, 3), 6.0))
    assert (obs[..., 5] > 0).all()  # every reel moves in at +6 V
    marl = MultiAgentVectorEnv(num_envs=2, n_robots=3, observations="proprio")
    assert marl.agent_observation_space().shape == (7,)
    pz = parallel_env(n_robots=3, observations="proprio")
    observations, _ = pz.reset(seed=0)
    assert pz.observation_space("robot_0").shape == observations["robot_0"].shape == (7,)
    with pytest.raises(CableMJError, match="observation set"):
        gymnasium.make("cable_mj/Reach3-v0", observations="telepathy")
