"""The oracle: centralised, model-based, with each episode's own physics and delay."""

from __future__ import annotations

import numpy as np

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import get_task, standard_episodes
from cable_mj.methods.oracle.planner import Oracle, oracle_policy
from cable_mj.physics.params import CableParams


def _level(name: str, n: int, count: int):
    task = get_task(name)
    params = task.params(n_robots=n)
    targets, draw = standard_episodes(task, params, "test", count)
    return params, targets, draw.episode_kwargs()


def test_the_oracle_succeeds_where_the_baseline_breaks_cables():
    params, targets, kwargs = _level("reach-heavy", 3, 4)
    oracle = run_episodes(params, oracle_policy(params), targets, **kwargs)
    baseline = run_episodes(params, baseline_policy(params), targets, **kwargs)
    assert oracle.success.all() and not oracle.broken.any()
    assert not baseline.success.any() and baseline.broken.all()


def test_each_episode_gets_its_own_physics_and_delay():
    params, targets, kwargs = _level("reach-random", 5, 6)
    assert len({p.mass for p in kwargs["physics"]}) == 6 and kwargs["delay"].max() > 0
    episodes = run_episodes(params, Oracle(), targets, **kwargs)
    assert episodes.success.all()


def test_a_delay_only_shifts_the_oracle_trajectory():
    """The oracle predicts through the delay queue with the known model, so a row delayed d
    periods follows the undelayed row's trajectory d periods later."""
    params = CableParams(n_robots=3, episode_s=4.0)
    targets = np.array([[0.12, -0.05]] * 3)
    episodes = run_episodes(params, Oracle(), targets, delay=np.array([0, 1, 3]), record=True)
    path = episodes.trajectories["obj_pos"]
    for b, d in ((1, 1), (2, 3)):
        np.testing.assert_allclose(path[b, d:], path[0, : path.shape[1] - d], atol=1e-9)
    assert episodes.success.all()


def test_the_oracle_runs_on_mujoco_as_on_the_twin():
    params = CableParams(n_robots=3, episode_s=4.0)
    targets = np.array([[0.1, 0.05], [-0.1, -0.08]])
    twin, mj = (
        run_episodes(params, Oracle(), targets, backend=b, delay=np.array([2, 0]), record=True)
        for b in ("twin", "mujoco")
    )
    np.testing.assert_allclose(twin.trajectories["obj_pos"], mj.trajectories["obj_pos"], atol=1e-7)
    assert mj.success.all()


def test_only_a_centralised_policy_is_handed_the_environment():
    seen = []

    class Spy:
        frame, centralised = "world", True

        def __call__(self, env):
            seen.append(env)
            return np.full((env.batch, env.params.n_robots), env.params.hold_voltage)

    params = CableParams(n_robots=3, episode_s=0.1, hold_s=0.1)
    run_episodes(params, Spy(), np.array([[0.05, 0.0]]))
    assert len(seen) == 5 and all(isinstance(e, BatchEnv) for e in seen)
