"""Tasks: seeded per-episode draws that every loop applies the same way."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cable_mj.envs import tasks
from cable_mj.envs.gymnasium import CableEnv, CableVectorEnv
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import scenario_set
from cable_mj.errors import CableMJError
from cable_mj.physics.params import inside_polygon

WOBBLY = tasks.Task(
    "wobbly",
    "a test task: every kind of draw",
    overrides=(("episode_s", 0.4), ("hold_s", 0.2)),
    ranges=(("mass", 0.01, 0.05), ("stiffness", 60.0, 120.0)),
    log_fields=("mass",),
    noise=(0.0, 0.02),
    delay=(0, 2),
)


@pytest.fixture
def wobbly(monkeypatch):
    monkeypatch.setitem(tasks.TASKS, "wobbly", WOBBLY)
    return WOBBLY


def test_draws_are_seeded_and_recorded(wobbly):
    params = wobbly.params(n_robots=3)
    a, b = (wobbly.draw(params, 50, np.random.default_rng(7)) for _ in range(2))
    assert a.rows() == b.rows() and set(a.rows()[0]) == {"mass", "stiffness", "delay", "noise"}
    assert all(0.01 <= p.mass <= 0.05 and 60 <= p.stiffness <= 120 for p in a.physics)
    assert set(a.delay) == {0, 1, 2} and params.episode_s == 0.4


def test_the_draw_changes_the_episodes(wobbly):
    params = wobbly.params(n_robots=3)
    targets = scenario_set(params, "test", 6)
    draw = wobbly.draw(params, 6, tasks.standard_rng(wobbly, 3, "test"))
    plain = run_episodes(params, baseline_policy(params), targets)
    drawn = run_episodes(params, baseline_policy(params), targets, seed=0, **draw.episode_kwargs())
    assert not np.array_equal(plain.cost, drawn.cost)


def test_vector_env_env_i_is_a_single_env_seeded_i_on_a_varying_task(wobbly, monkeypatch):
    monkeypatch.setitem(tasks.TASKS, "wobbly", tasks.Task(**{**vars(WOBBLY), "noise": (0.0, 0.0)}))
    envs = CableVectorEnv(num_envs=3, task="wobbly")
    obs, _ = envs.reset(seed=4)
    singles = [CableEnv(task="wobbly") for _ in range(3)]
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(env.reset(seed=4 + i)[0], obs[i])
    np.testing.assert_array_equal(envs._teams.batch.delay, [s._teams.batch.delay[0] for s in singles])
    np.testing.assert_array_equal(
        envs._teams.batch.rows.constants, np.concatenate([s._teams.batch.rows.constants for s in singles], axis=1)
    )


def test_sensor_noise_repeats_with_the_seed(wobbly):
    runs = []
    for _ in range(2):
        envs = CableVectorEnv(num_envs=4, task="wobbly")
        obs, _ = envs.reset(seed=1)
        runs.append([obs] + [envs.step(np.full((4, 3), 2.0))[0] for _ in range(5)])
    np.testing.assert_array_equal(runs[0], runs[1])


LEVELS = ("reach-fast", "reach-heavy", "reach-edge", "reach-noisy", "reach-random")


def test_the_ladder_levels_say_why_and_reach_random_covers_them():
    assert set(LEVELS) < set(tasks.TASKS)
    rand = tasks.TASKS["reach-random"]
    ranges = {name: (low, high) for name, low, high in rand.ranges}
    nominal = rand.params()
    for name in LEVELS:
        level = tasks.TASKS[name]
        assert len(level.why) > 100
        for field, value in level.overrides:
            low, high = ranges.get(field, (getattr(nominal, field),) * 2)
            assert low <= value <= high, (name, field)
        assert rand.noise[0] <= level.noise[0] <= level.noise[1] <= rand.noise[1]
        assert rand.delay[0] <= level.delay[0] <= level.delay[1] <= rand.delay[1]
    assert tasks.TASKS["reach-noisy"].delay == (1, 3)


def test_reach_keeps_the_paper_targets_and_edge_targets_lie_in_the_ring():
    reach = tasks.TASKS["reach"]
    params = reach.params(n_robots=5)
    np.testing.assert_array_equal(tasks.standard_targets(reach, params, "test"), scenario_set(params, "test"))
    edge = tasks.TASKS["reach-edge"]
    params = edge.params(n_robots=3)
    targets = tasks.standard_targets(edge, params, "test")
    inner = params.replace(workspace_scale=0.8).workspace
    assert len(targets) == 100 and not inside_polygon(inner, targets).any()
    assert inside_polygon(params.workspace, targets).all() and params.workspace_scale == 0.9
    np.testing.assert_array_equal(targets, tasks.standard_targets(edge, params, "test"))


def test_standard_episodes_repeat_and_seed_the_noise():
    noisy = tasks.TASKS["reach-noisy"]
    params = noisy.params(n_robots=3)
    (t1, d1), (t2, d2) = (tasks.standard_episodes(noisy, params, "test", 8) for _ in range(2))
    np.testing.assert_array_equal(t1, t2)
    assert d1.rows() == d2.rows() and d1.seed is not None and set(d1.delay) <= {1, 2, 3}
    a, b = (run_episodes(params, baseline_policy(params), t1, **d.episode_kwargs()) for d in (d1, d2))
    np.testing.assert_array_equal(a.cost, b.cost)
    _, other = tasks.standard_episodes(noisy, params, "validation", 8)
    assert other.rows() != d1.rows()


@pytest.mark.parametrize("name", LEVELS)
def test_every_level_is_a_gymnasium_id_that_passes_check_env(name):
    env = gymnasium.make(f"cable_mj/{tasks.TASKS[name].camel()}5-v0")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (5, 4) and env.unwrapped.task.name == name
    env.close()


def test_unknown_task_is_a_one_line_error():
    with pytest.raises(CableMJError, match="unknown task 'swim'"):
        tasks.get_task("swim")
