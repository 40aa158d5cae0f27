"""Multi-agent views: PettingZoo's API check, robots kept apart, the batched view's per-agent
rewards and centralised state."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from cable_mj.envs.marl import MultiAgentVectorEnv, parallel_env
from cable_mj.errors import CableMJError

SHORT = {"episode_s": 0.4, "hold_s": 0.2}


@pytest.mark.parametrize("n, frame", [(3, "world"), (5, "robot")])
def test_parallel_env_passes_pettingzoo_api_test(n, frame):
    parallel_api_test(parallel_env(n_robots=n, frame=frame, **SHORT), num_cycles=60)


def test_each_agent_sees_only_its_own_row_and_shares_the_reward():
    par = parallel_env(n_robots=5, targets=[[0.1, 0.05]])
    obs, _ = par.reset(seed=3)
    volts = np.array([12.0, -12.0, 3.0, 0.0, 1.9])
    for _ in range(3):
        obs, rewards, *_ = par.step({f"robot_{i}": volts[i : i + 1] for i in range(5)})
    team = par.team
    assert set(obs) == {f"robot_{i}" for i in range(5)} and all(o.shape == (4,) for o in obs.values())
    rows = team._teams.batch.observe()[0]
    np.testing.assert_array_equal(np.stack([obs[f"robot_{i}"] for i in range(5)]), rows)
    assert len(set(rewards.values())) == 1 and next(iter(rewards.values())) != 0.0
    assert par.state().shape == (6 + 3 * 5,)


def test_batched_view_gives_per_agent_rewards_and_a_central_state():
    env = MultiAgentVectorEnv(num_envs=8, n_robots=4, frame="robot", **SHORT)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (8, 4, 4) and env.agents == ["robot_0", "robot_1", "robot_2", "robot_3"]
    state = env.state()
    assert state.shape == (8, 6 + 3 * 4)
    np.testing.assert_allclose(state[:, 6:10], np.broadcast_to(state[0, 6:10], (8, 4)))  # every team starts at home
    obs, rewards, terminated, truncated, _ = env.step(np.full((8, 4), 4.0))
    assert rewards.shape == (8, 4) and np.all(rewards == rewards[:, :1])
    assert env.agent_observation_space().shape == (4,) and env.agent_action_space().shape == (1,)


def test_missing_agent_action_is_an_error():
    par = parallel_env(n_robots=3)
    par.reset(seed=0)
    with pytest.raises(CableMJError, match=r"no action for \['robot_2'\]"):
        par.step({"robot_0": [0.0], "robot_1": [0.0]})
