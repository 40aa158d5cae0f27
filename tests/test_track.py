"""Moving targets: the paths, their speed limit, the ``track`` task in every loop, the video."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cable_mj.cli import main
from cable_mj.envs import moving_targets as paths
from cable_mj.envs.gymnasium import CableVectorEnv
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import get_task
from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams, inside_polygon
from cable_mj.reports import tracking
from cable_mj.reports.render import simulate


def test_speed_limit_is_one_spool_reeling_in_at_full_voltage_against_the_home_tension():
    for n in (3, 4, 5, 8):
        p = CableParams(n_robots=n)
        tension = p.stiffness * (p.initial_cable_length - p.rest_length)
        assert paths.speed_limit(p) == pytest.approx(p.noload_speed * (1 - tension / p.stall_force), rel=1e-9)
    faster = CableParams(noload_speed=0.2)
    assert paths.speed_limit(faster) == pytest.approx(2 * paths.speed_limit(CableParams()))


@pytest.mark.parametrize("shape", paths.SHAPES)
@pytest.mark.parametrize("n", [3, 5])
def test_paths_stay_in_the_workspace_at_their_speed(shape, n):
    p = CableParams(n_robots=n)
    speed = 0.05
    path = paths.path(p, shape, speed, np.random.default_rng(3))
    assert path.shape == (p.n_control_steps + 1, 2)
    assert inside_polygon(p.workspace, path).all()
    step_speed = np.linalg.norm(np.diff(path, axis=0), axis=1) / p.control_period
    if shape == "figure-eight":  # fastest at the crossing
        assert step_speed.max() == pytest.approx(speed, rel=1e-3) and step_speed.min() < 0.6 * speed
    else:  # constant speed (waypoint corners cut a little)
        assert np.median(step_speed) == pytest.approx(speed, rel=1e-4) and step_speed.max() <= speed * (1 + 1e-9)
    np.testing.assert_array_equal(path, paths.path(p, shape, speed, np.random.default_rng(3)))


def test_bad_paths_are_one_line_errors():
    with pytest.raises(CableMJError, match="unknown path shape 'spiral'"):
        paths.path(CableParams(), "spiral", 0.05, np.random.default_rng(0))
    with pytest.raises(CableMJError, match="path speed must be > 0"):
        paths.path(CableParams(), "circle", 0.0, np.random.default_rng(0))


def test_track_draws_recorded_paths_below_the_speed_limit():
    task, p = get_task("track"), CableParams(n_robots=3)
    draw = tracking.standard_paths(p, 30)
    assert draw.paths.shape == (30, p.n_control_steps + 1, 2) and draw.track_from_s == task.settle_s
    limit = paths.speed_limit(p)
    assert (draw.values["speed_ms"] >= task.speed[0] * limit).all()
    assert (draw.values["speed_ms"] <= task.speed[1] * limit).all()
    assert set(draw.values["shape"]) == {0, 1, 2}
    assert {"shape", "speed_ms"} <= set(draw.rows()[0])
    np.testing.assert_array_equal(draw.paths, tracking.standard_paths(p, 30).paths)


def test_tracking_scores_a_moving_target_after_the_settle_time():
    p = CableParams(n_robots=5)
    result = tracking.evaluate(p, baseline_policy(p), count=6)
    assert result["n"] == 6 and result["broken"] == 0
    assert 0 < result["mean_rms_error_m"] < result["mean_max_error_m"] < 0.1
    assert 0 <= result["mean_inside_fraction"] <= 1
    assert sum(b["n"] for b in result["by_shape"].values()) == 6
    # the same paths held still at their first point are tracked better
    draw = tracking.standard_paths(p, 6)
    still = run_episodes(p, baseline_policy(p), draw.paths[:, 0], track_from_s=draw.track_from_s)
    assert np.nanmean(still.rms_error) < result["mean_rms_error_m"]


def test_run_episodes_takes_targets_or_paths_not_both():
    p = CableParams(n_robots=3)
    draw = tracking.standard_paths(p, 2)
    with pytest.raises(CableMJError, match="targets or target paths, not both"):
        run_episodes(p, baseline_policy(p), draw.paths[:, 0], paths=draw.paths)


def test_vector_env_on_track_moves_each_target_along_its_drawn_path():
    envs = CableVectorEnv(num_envs=3, task="track", n_robots=3)
    envs.reset(seed=0)
    batch = envs._teams.batch
    start = batch.targets.copy()
    np.testing.assert_array_equal(start, batch.paths[:, 0])
    for _ in range(10):
        envs.step(np.full((3, 3), 1.9))
    np.testing.assert_array_equal(batch.targets, batch.paths[:, 10])
    assert np.linalg.norm(batch.targets - start, axis=1).min() > 0.005
    with pytest.raises(CableMJError, match="takes no targets"):
        CableVectorEnv(num_envs=1, task="track", targets=[[0.1, 0.0]])


def test_simulate_records_the_moving_target_for_the_video():
    p = CableParams(n_robots=3).with_episode(0.5)
    path = paths.path(p, "circle", 0.06, np.random.default_rng(0))
    traj = simulate(p, baseline_policy(p), None, backend="twin", path=path)
    # the last sample (t_K, the episode's end) shows the target of the last period
    np.testing.assert_array_equal(traj["target_path"][:-1], path[: len(traj["time"]) - 1])
    np.testing.assert_array_equal(traj["target"], path[0])


def test_the_comparison_command_writes_its_table(tmp_path, capsys):
    assert (
        main(
            [
                "tracking",
                "--methods",
                "baseline",
                "gfs-shared",
                "--robots",
                "3",
                "--n-test",
                "3",
                "--videos",
                "0",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "track.json").read_text())
    assert [(r["method"], r["n_robots"], r["n"]) for r in doc["rows"]] == [("baseline", 3, 3), ("gfs-shared", 3, 3)]
    text = (tmp_path / "track.md").read_text()
    assert "cable-mj tracking --methods baseline gfs-shared" in text and "| gfs-shared | 3 |" in text


def test_suite_track_moves_the_target_as_the_batched_env_does():
    from cable_mj.envs import suite
    from cable_mj.envs.batch import BatchEnv

    env = suite.load("cable3", "track", task_kwargs={"random": 2})
    p = env.task.params
    policy = baseline_policy(p)
    ts, rewards, targets = env.reset(), [], []
    path = env.task._path
    while not ts.last():
        ts = env.step(policy(ts.observation["inputs"][None])[0])
        rewards.append(ts.reward)
        targets.append(ts.observation["target"].copy())
    # what the robots see after period k: the target of period k + 1 (the last: held)
    np.testing.assert_array_equal(targets[:-1], path[1 : len(targets)])
    batch = BatchEnv(p, 1)
    inputs, batch_rewards = batch.reset(paths=path[None]), []
    while batch.running.any():
        inputs, reward, *_ = batch.step(policy(inputs))
        batch_rewards.append(reward[0])
    np.testing.assert_allclose(ts.observation["object_position"], batch.state().obj_pos[0], atol=1e-7)
    np.testing.assert_allclose(rewards, batch_rewards, atol=1e-7)


def test_a_moving_targets_reward_is_the_progress_toward_the_target_of_that_period():
    from cable_mj.envs.batch import BatchEnv

    p = CableParams(n_robots=3).with_episode(0.5)
    path = paths.path(p, "circle", 0.06, np.random.default_rng(1))
    env = BatchEnv(p, 1, record=True)
    env.reset(paths=path[None])
    rewards = [env.step(np.full((1, 3), 2.5))[1][0] for _ in range(p.n_control_steps)]
    pos = env.episodes().trajectories["obj_pos"][0]
    k = np.arange(p.n_control_steps)
    gained = np.linalg.norm(pos[k] - path[k], axis=1) - np.linalg.norm(pos[k + 1] - path[k], axis=1)
    np.testing.assert_allclose(rewards, gained, atol=1e-12)
