"""The oracle: centralised, model-based, with each episode's own physics and delay."""

from __future__ import annotations

import numpy as np

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import get_task, standard_episodes
from cable_mj.methods.oracle import planner
from cable_mj.methods.oracle.planner import Oracle, oracle_policy, predict, reel_law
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


def test_the_oracle_predicts_the_state_its_commands_take_effect_in():
    """On the twin the oracle's model is the twin: the state it predicts through each row's delay
    queue is, to the bit, the state that row reaches once the queued voltages are applied."""
    params = CableParams(n_robots=3, episode_s=2.0)
    env = BatchEnv(params, 4)
    env.reset(np.array([[0.1, 0.05], [-0.1, 0.02], [0.0, -0.12], [0.08, 0.08]]), delay=np.array([0, 1, 2, 3]))
    oracle = Oracle()
    for _ in range(6):  # under way, with commands in every queue
        env.step(oracle(env))
    predicted = predict(env, env.state(), env.committed(), env.delay)
    for periods in range(4):
        now = env.state()
        b = periods  # row b is delayed b periods: the queue decides its next b periods
        for got, want in ((now.obj_pos, predicted.obj_pos), (now.reel_pos, predicted.reel_pos)):
            np.testing.assert_array_equal(got[b], want[b])
        env.step(np.full((4, 3), params.max_voltage))  # issued now: felt only after each row's delay


def test_the_oracle_command_brings_each_reel_to_its_goal_in_one_period():
    """The command is the voltage that moves each reel to its goal in one period; the simulated
    corrections take up what the stiff-velocity-source guess misses."""
    params = CableParams(n_robots=3)
    env = BatchEnv(params, 2)
    env.reset(np.array([[0.1, 0.05], [-0.1, 0.02]]))
    start = env.state()
    goal = start.reel_pos + np.array([[4e-4, -2e-4, 0.0], [-3e-4, 0.0, 2e-4]])
    misses = []
    for corrections in (0, 2):
        env.reset(np.array([[0.1, 0.05], [-0.1, 0.02]]))
        env.step(reel_law(env, env.state(), goal, corrections))
        misses.append(np.abs(env.state().reel_pos - goal).max())
    assert misses[1] < 1e-11 and misses[0] > 1e-8  # each correction takes ~1000x off the miss


def test_an_episode_runs_the_same_alone_as_in_a_batch():
    """The oracle's law is row by row: an episode alone (a batch of one, as ``cable-mj render`` and
    the study's videos run it) follows its trajectory in a batch to the bit. Before the law's
    kernels, a batch of one let each simulated correction advance the state the next one started
    from (a one-row state's columns are views of it, not copies): 1.7 mm off within 1 s."""
    params = CableParams(n_robots=3, episode_s=1.0)
    targets = np.array([[0.1, 0.05], [-0.08, 0.02]])
    alone = run_episodes(params, Oracle(), targets[:1], record=True)
    batch = run_episodes(params, Oracle(), targets, record=True)
    np.testing.assert_array_equal(alone.trajectories["obj_pos"][0], batch.trajectories["obj_pos"][0])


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


def test_the_prediction_leaves_the_state_it_starts_from_alone():
    params = CableParams(n_robots=3)
    env = BatchEnv(params, 1)  # one row: the case where contiguous columns of the state are views of it
    env.reset(np.array([[0.1, 0.05]]))
    state = env.state()
    before = state.reel_pos.copy(), state.obj_pos.copy()
    predict(env, state, np.full((1, 1, 3), params.max_voltage), np.ones(1, dtype=np.int64))
    np.testing.assert_array_equal(state.reel_pos, before[0])
    np.testing.assert_array_equal(state.obj_pos, before[1])


def test_an_episode_planned_again_is_solved_once_and_to_the_same_plan(monkeypatch):
    """The goal tensions of a question already asked come from the memo: the same plan to the
    bit, no LP solved again, and a caller writing into its answer does not change the memo's."""
    params, targets, kwargs = _level("reach-random", 3, 4)
    env = BatchEnv(params, 4)
    env.reset(targets, physics=kwargs["physics"], delay=kwargs["delay"])
    planner._SOLVED.clear()
    first = planner.plan(env, np.arange(4), Oracle())
    solved = []
    real = planner._solve_goal_tensions
    monkeypatch.setattr(planner, "_solve_goal_tensions", lambda *a: solved.append(1) or real(*a))
    again = planner.plan(env, np.arange(4), Oracle())
    assert solved == []
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    question = (
        np.array([[1.0, 0.0], [-0.5, 0.8], [-0.5, -0.8]]),
        np.zeros(3),
        30.0,
        env.rows.constants[:, 0],
        10.0,
        Oracle(),
    )
    planner._goal_tensions(*question)[:] = np.nan
    assert np.isfinite(planner._goal_tensions(*question)).all() and len(solved) == 1
    planner._SOLVED.clear()
    fresh = planner.plan(env, np.arange(4), Oracle())
    assert len(solved) == 1 + 4
    for a, b in zip(first, fresh):
        np.testing.assert_array_equal(a, b)
