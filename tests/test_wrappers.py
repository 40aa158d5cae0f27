"""PettingZoo and Gymnasium wrappers pass their libraries' API checks and keep robots apart."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from cable_mj.errors import CableMJError
from cable_mj.wrappers import gym_env, parallel_env

SHORT = {"time_limit": 0.4}  # 20 control steps: the API checks see many episode ends


@pytest.mark.parametrize("n, frame", [(3, "world"), (5, "robot")])
def test_parallel_env_passes_pettingzoo_api_test(n, frame):
    parallel_api_test(parallel_env(n_robots=n, frame=frame, **SHORT), num_cycles=60)


def test_gym_env_passes_gymnasium_checker():
    check_env(gym_env(n_robots=3, **SHORT), skip_render_check=True)


def test_each_agent_sees_only_its_own_inputs_and_shares_the_reward():
    par, team = parallel_env(n_robots=5, targets=[[0.1, 0.05]]), gym_env(n_robots=5, targets=[[0.1, 0.05]])
    obs, _ = par.reset(seed=3)
    flat, _ = team.reset(seed=3)
    volts = np.array([12.0, -12.0, 3.0, 0.0, 1.9])
    for _ in range(3):
        obs, rewards, *_ = par.step({f"robot_{i}": volts[i:i + 1] for i in range(5)})
        flat, reward, *_ = team.step(volts)
    assert set(obs) == {f"robot_{i}" for i in range(5)} and all(o.shape == (4,) for o in obs.values())
    np.testing.assert_array_equal(np.concatenate([obs[f"robot_{i}"] for i in range(5)]), flat)
    assert set(rewards.values()) == {reward} and reward != 0.0


def test_break_terminates_and_time_limit_truncates():
    par = parallel_env(n_robots=3, targets=[[0.0, 0.0]])
    par.reset()
    done = {}
    while par.agents:
        _, _, done, truncated, infos = par.step({a: np.array([12.0]) for a in par.agents})
    assert all(done.values()) and not any(truncated.values()) and infos["robot_0"]["break_time"] < 20
    team = gym_env(n_robots=3, **SHORT)
    team.reset(seed=0)
    for _ in range(20):
        _, _, terminated, truncated, _ = team.step(np.full(3, 1.9))
    assert truncated and not terminated


def test_missing_agent_action_and_bad_frame_are_errors():
    par = parallel_env(n_robots=3)
    par.reset(seed=0)
    with pytest.raises(CableMJError, match=r"no action for \['robot_2'\]"):
        par.step({"robot_0": [0.0], "robot_1": [0.0]})
    with pytest.raises(CableMJError, match="unknown input frame"):
        gym_env(frame="polar")
