"""The dm_control suite: dm_env contract on every task, and the evaluator's episode semantics."""

from __future__ import annotations

import unittest

import numpy as np
import pytest
from dm_env import test_utils

from cable_mj.envs import observations, suite
from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.observations import scaled_inputs
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.suite.cable import REACHED_RGBA, make_environment
from cable_mj.envs.target_sets import check_targets
from cable_mj.envs.tasks import TASKS, Task
from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams, inside_polygon
from cable_mj.physics.twin import Twin

TARGET = [0.1, -0.05]


def _env_case(domain: str, task: str, observations: str = "paper") -> type:
    """An EnvironmentTestMixin case for one suite entry, with a 10-control-step episode."""

    class Case(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            kwargs = {"random": 0, "time_limit": 0.2, "observations": observations}
            return suite.load(domain, task, task_kwargs=kwargs)

        def make_action_sequence(self):
            """Seeded random voltages, long enough to end an episode and start the next."""
            spec = self.environment.action_spec()
            rng = np.random.default_rng(0)
            for _ in range(25):
                yield rng.uniform(spec.minimum, spec.maximum)

    name = f"{domain.title()}{task.title()}{'' if observations == 'paper' else observations.title()}"
    Case.__name__ = Case.__qualname__ = f"Test{name}Environment"
    return Case


CASES = [_env_case(*entry) for entry in suite.ALL_TASKS] + [_env_case("cable5", "reach-random", "proprio")]
globals().update({case.__name__: case for case in CASES})


def _load(n=3, **task_kwargs):
    return suite.load("cable", "reach", task_kwargs={"n_robots": n, "random": 0, **task_kwargs})


def test_all_tasks_lists_every_task_in_every_domain():
    assert suite.ALL_TASKS == tuple((d, t) for d in ("cable", "cable3", "cable5") for t in TASKS)
    assert suite.BENCHMARKING == tuple((d, t) for d in ("cable3", "cable5") for t in TASKS)
    assert {"reach-fast", "reach-heavy", "reach-edge", "reach-noisy", "reach-random"} < set(TASKS)


def test_domains_set_the_team_and_control_step():
    env = suite.load("cable5", "reach", task_kwargs={"random": 1})
    assert env.action_spec().shape == (5,)
    np.testing.assert_array_equal(env.action_spec().maximum, 12.0)
    assert env.control_timestep() == pytest.approx(0.02)
    ts = env.reset()
    assert ts.observation["inputs"].shape == (5, 4)
    layout = [[0.5, 0.0], [-0.3, 0.4], [-0.3, -0.4], [0.1, -0.6]]
    env = suite.load("cable", "reach", task_kwargs={"robot_positions": layout, "random": 1})
    np.testing.assert_allclose(env.physics.robot_positions(), layout)


def test_reset_is_home_with_hold_voltage_and_target_placed():
    env = _load(targets=[TARGET, [0.0, 0.1]])
    params = env.task.params
    for target in (TARGET, [0.0, 0.1], TARGET):
        ts = env.reset()
        np.testing.assert_allclose(ts.observation["target"], target)
        np.testing.assert_allclose(env.physics.target(), target)
        np.testing.assert_allclose(env.physics.cable_lengths(), params.initial_cable_length)
        np.testing.assert_allclose(env.physics.voltages(), params.hold_voltage)
        np.testing.assert_array_equal(ts.observation["object_velocity"], 0.0)


def test_sampled_targets_are_seeded_and_inside_the_workspace():
    a = [_load(random=7).reset().observation["target"] for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    env = _load(random=7)
    targets = np.array([env.reset().observation["target"] for _ in range(5)])
    assert len(np.unique(targets, axis=0)) == 5
    check_targets(env.task.params, targets)


def test_observations_are_scaled_inputs_of_the_physics_state():
    env = _load(targets=[TARGET])
    env.reset()
    for _ in range(5):
        ts = env.step([12.0, -3.0, 1.0])
    ph, params = env.physics, env.task.params
    args = (params, ph.robot_positions(), ph.object_position()[None], ph.object_velocity()[None], ph.target()[None])
    np.testing.assert_array_equal(ts.observation["inputs"], scaled_inputs(*args, frame="world")[0])
    np.testing.assert_array_equal(ts.observation["inputs_robot_frame"], scaled_inputs(*args, frame="robot")[0])
    assert np.abs(ts.observation["object_velocity"]).max() > 0


def test_reward_is_eqn3_distance_gained_over_the_control_step():
    env = _load(targets=[TARGET])
    ts = env.reset()
    for volts in ([12.0, -12.0, 0.0], [0.0, 12.0, 3.0], [1.9, 1.9, 1.9]):
        before = np.linalg.norm(ts.observation["object_position"] - TARGET)
        ts = env.step(volts)
        after = np.linalg.norm(ts.observation["object_position"] - TARGET)
        assert ts.reward == pytest.approx(before - after, abs=1e-15)
        assert ts.reward != 0.0


def test_cable_break_ends_the_episode_at_the_physics_step_with_discount_zero():
    env = _load(targets=[TARGET])
    ts = env.reset()
    steps = 0
    while not ts.last():  # reeling in on every spool stretches every cable toward 2 m
        ts = env.step([12.0, 12.0, 12.0])
        steps += 1
    ph = env.physics
    assert ts.discount == 0.0 and ph.broken()
    t_break = ph.break_time()
    assert t_break < 20.0 and steps == int(np.ceil(t_break / 0.02 - 1e-9))
    assert ph.data.time == pytest.approx(t_break, abs=1e-9)  # frozen at the breaking step
    assert ph.cable_lengths().max() > 2.0
    twin = Twin(env.task.params)
    state = twin.home(1)
    for _ in range(round(t_break / 0.001) - 1):
        twin.step(state, [[12.0] * 3])
    assert not state.broken[0] and twin.cable_lengths(state).max() <= 2.0
    assert env.reset().observation is not None and not env.physics.broken()


def test_physics_copy_keeps_state_and_accessors():
    env = _load(targets=[TARGET])
    env.reset()
    env.step([12.0, 0.0, 0.0])
    twin = env.physics.copy()
    np.testing.assert_array_equal(twin.cable_lengths(), env.physics.cable_lengths())
    twin.step(20)
    assert twin.data.time == pytest.approx(env.physics.data.time + 0.02) and not twin.broken()


def test_bad_actions_and_names_raise_one_line_errors():
    env = _load()
    env.reset()
    for bad in ([np.nan, 0.0, 0.0], [0.0, np.inf, 0.0]):
        with pytest.raises(CableMJError, match="NaN or infinity"):
            env.step(bad)
    with pytest.raises(CableMJError, match="unknown domain 'foo'; expected one of"):
        suite.load("foo", "reach")
    with pytest.raises(CableMJError, match="unknown task 'swim'"):
        suite.load("cable3", "swim")
    with pytest.raises(CableMJError, match="use domain 'cable'"):
        suite.load("cable3", "reach", task_kwargs={"n_robots": 4})
    with pytest.raises(CableMJError, match="outside"):
        _load(targets=[[0.5, 0.5]])
    with pytest.raises(CableMJError, match="bad cable task option"):
        _load(colour="red")


@pytest.mark.parametrize("n", [3, 5])
def test_baseline_episode_matches_the_twin(n):
    params = CableParams(n_robots=n)
    policy = baseline_policy(params)
    target = np.array([[0.08, 0.05]])
    env = suite.load(f"cable{n}", "reach", task_kwargs={"targets": target})
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts.observation["inputs"][None])[0])
    twin = Twin(params)
    state = twin.home(1)
    for _ in range(params.n_control_steps):
        inputs = scaled_inputs(params, params.robots, state.obj_pos, state.obj_vel, target)
        twin.step(state, policy(inputs), params.substeps)
    assert env.physics.data.time == pytest.approx(params.episode_s)
    np.testing.assert_allclose(ts.observation["object_position"], state.obj_pos[0], atol=1e-6)
    assert np.linalg.norm(state.obj_pos[0] - target[0]) < 0.02  # the baseline does arrive


def test_reward_at_reset_is_zero_and_visualize_reward_steps_and_renders():
    """The object turns green on target and keeps its own colour far away; stepping and
    rendering with visualize_reward work."""
    colours = {}
    for name, target in (("far", [0.2, 0.0]), ("on", [0.0, 0.01])):
        env = suite.load("cable3", "reach", task_kwargs={"targets": [target]}, visualize_reward=True)
        default = env.physics.named.model.mat_rgba["object"].copy()
        env.reset()
        assert env.task.get_reward(env.physics) == 0.0
        for _ in range(5):
            assert np.isfinite(env.step([1.9] * 3).reward)
        colours[name] = env.physics.named.model.mat_rgba["object"].copy()
        image = env.physics.render(48, 64, camera_id="top")
        assert image.shape == (48, 64, 3) and image.std() > 5
    np.testing.assert_allclose(colours["far"], default)
    np.testing.assert_allclose(colours["on"], REACHED_RGBA)


def test_drawn_physics_and_delay_run_as_in_the_batched_env():
    """A task's draws in MuJoCo (the model recompiled per episode, kernels.command's delay queue)
    give the twin's episode under the same physics and delay."""
    drawn = Task(
        "drawn",
        "test",
        overrides=(("episode_s", 1.0),),
        ranges=(("mass", 0.02, 0.2), ("stiffness", 80.0, 110.0)),
        delay=(1, 3),
    )
    params = drawn.params(n_robots=3)
    env = make_environment(params, targets=[TARGET], random=3, task=drawn)
    policy = baseline_policy(params)
    for _ in range(2):
        ts = env.reset()
        episode = env.physics.params
        assert episode.mass == env.task.draw_values["mass"] and episode.mass != params.mass
        np.testing.assert_allclose(env.physics.named.model.body_mass["object"], episode.mass)
        while not ts.last():
            ts = env.step(policy(ts.observation["inputs"][None])[0])
        batch = BatchEnv(params, 1, record=True)
        inputs = batch.reset(np.array([TARGET]), physics=[episode], delay=np.array([env.task.draw_values["delay"]]))
        while batch.running.any():
            inputs, *_ = batch.step(policy(inputs))
        np.testing.assert_allclose(ts.observation["object_position"], batch.state().obj_pos[0], atol=1e-7)


def test_sensor_noise_reaches_the_robots_inputs_only():
    env = suite.load("cable3", "reach-noisy", task_kwargs={"random": 5})
    ts = env.reset()
    std = env.task.draw_values["noise"]
    assert 0.005 <= std <= 0.015 and env.task.draw_values["delay"] in (1, 2, 3)
    ph, params = env.physics, env.task.params
    clean = scaled_inputs(
        params, ph.robot_positions(), ph.object_position()[None], ph.object_velocity()[None], ph.target()[None]
    )[0]
    error = ts.observation["inputs"] - clean
    assert 0.3 * std < error.std() < 3 * std
    np.testing.assert_array_equal(ts.observation["object_position"], ph.object_position())
    again = suite.load("cable3", "reach-noisy", task_kwargs={"random": 5}).reset()
    np.testing.assert_array_equal(again.observation["inputs"], ts.observation["inputs"])


def test_edge_targets_come_from_the_ring():
    env = suite.load("cable5", "reach-edge", task_kwargs={"random": 2})
    targets = np.array([env.reset().observation["target"] for _ in range(10)])
    params = env.task.params
    assert not inside_polygon(params.replace(workspace_scale=0.8).workspace, targets).any()
    check_targets(params, targets)


def test_proprio_observations_are_the_batched_envs(monkeypatch):
    """``observations="proprio"``: each robot's inputs gain its own reel, reel speed and motor
    current, the batched environment's readings of the same episode (noise off to compare them;
    the motors drawn, so the current's back-EMF is the episode's), in both frames."""
    monkeypatch.setattr(observations, "PROPRIO_NOISE", (0.0, 0.0, 0.0))
    drawn = Task(
        "drawn",
        "test",
        overrides=(("episode_s", 0.4), ("hold_s", 0.2)),
        ranges=(("noload_speed", 0.8, 2.5),),
        delay=(1, 2),
    )
    params = drawn.params(n_robots=3)
    env = make_environment(params, targets=[TARGET], random=4, task=drawn, observations="proprio")
    ts = env.reset()
    episode = env.physics.params
    assert ts.observation["inputs"].shape == ts.observation["inputs_robot_frame"].shape == (3, 7)
    batch = BatchEnv(params, 1, observations="proprio")
    inputs = batch.reset(np.array([TARGET]), physics=[episode], delay=np.array([env.task.draw_values["delay"]]))
    policy = baseline_policy(params)
    readings = []
    while not ts.last():
        np.testing.assert_allclose(ts.observation["inputs"], inputs[0], atol=1e-6)
        np.testing.assert_array_equal(ts.observation["inputs"][:, 4:], ts.observation["inputs_robot_frame"][:, 4:])
        readings.append(ts.observation["inputs"][:, 4:])
        volts = policy(inputs[:, :, :4])
        ts = env.step(volts[0])
        inputs, *_ = batch.step(volts)
    assert np.ptp(np.array(readings), axis=0).min() > 1e-3  # every reading moved over the episode
    with pytest.raises(CableMJError, match="observation set"):
        suite.load("cable3", "reach", task_kwargs={"observations": "camera"})
