"""The decentralised bound: every robot simulates the team in its own head (methods/bound/mind.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cable_mj import methods
from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import get_task, standard_episodes, standard_targets
from cable_mj.errors import CableMJError
from cable_mj.methods.bound.adaptive import adaptive_policy
from cable_mj.methods.bound.mind import bound_policy
from cable_mj.methods.oracle.planner import oracle_policy
from cable_mj.methods.team import parse_team
from cable_mj.reports import faults, ladder


def _level(name: str, n: int, count: int):
    task = get_task(name)
    params = task.params(n_robots=n)
    targets, draw = standard_episodes(task, params, "test", count)
    return params, targets, draw.episode_kwargs()


@pytest.mark.parametrize("level", ["reach-random", "reach-noisy"])
def test_with_the_physics_known_the_bound_scores_what_the_oracle_does(level):
    """Each robot's mind is the twin under the briefed physics, so on the twin it follows the true
    state exactly: the same episodes as the centralised oracle (noise and delay included)."""
    params, targets, kwargs = _level(level, 3, 6)
    bound = run_episodes(params, bound_policy(params), targets, **kwargs)
    oracle = run_episodes(params, oracle_policy(params), targets, **kwargs)
    assert bound.success.tolist() == oracle.success.tolist() and bound.success.all()
    for field in ("arrival_time", "cost", "sse", "energy_j"):  # the same computation: equal to rounding
        np.testing.assert_allclose(getattr(bound, field), getattr(oracle, field), rtol=1e-12, atol=1e-15)


def _student(params):
    return methods.load_policy("student", params)


def _ppo_memory(params):
    return methods.load_policy("ppo-memory", params)


@pytest.mark.parametrize("make", [bound_policy, adaptive_policy, _student, _ppo_memory])
def test_robot_i_voltage_depends_on_no_other_robot_inputs(make):
    """Two teams briefed alike (the bounds, and the learners with memory); one is fed the true
    inputs, the other the same with every other robot's row replaced by noise or permuted:
    robot i's voltages agree at every period."""
    params, targets, kwargs = _level("reach-random", 3, 4)
    rng = np.random.default_rng(7)
    env = BatchEnv(params, len(targets), observations=make(params).observations)
    inputs = env.reset(targets, physics=kwargs["physics"], delay=kwargs["delay"], noise=kwargs["noise"], seed=1)
    teams = {i: make(params) for i in range(params.n_robots)}
    truth = make(params)
    for policy in (truth, *teams.values()):
        policy.brief(env.briefing())
    for _ in range(60):
        volts = truth(inputs)
        for i, policy in teams.items():
            other = np.arange(params.n_robots) != i
            corrupted = inputs.copy()
            corrupted[:, other] = rng.uniform(-1, 1, corrupted[:, other].shape)[:, ::-1]
            assert np.array_equal(policy(corrupted)[:, i], volts[:, i])
        inputs, *_ = env.step(volts)


def test_the_bound_needs_its_briefing():
    params = get_task("reach").params(n_robots=3)
    with pytest.raises(CableMJError, match="not briefed"):
        bound_policy(params)(np.zeros((2, 3, 4)))
    with pytest.raises(CableMJError, match="not briefed"):
        adaptive_policy(params)(np.zeros((2, 3, 7)))
    targets = standard_targets(get_task("reach"), params, "test", 2)
    env = BatchEnv(params, 2)
    env.reset(targets)
    for make, width in ((bound_policy, 4), (adaptive_policy, 7)):
        policy = make(params)
        policy.brief(env.briefing())
        with pytest.raises(CableMJError, match="briefed on 2 episodes, got 3 input rows"):
            policy(np.zeros((3, 3, width)))


def test_the_adaptive_bound_measures_its_motor_and_reaches_the_random_level():
    """Told nothing of the episode's mass, motors or cables, each robot takes its motor speed
    from its own reel and current readings, within a few percent of the truth (noise, delays
    included), and the team succeeds where the physics was drawn."""
    params, targets, kwargs = _level("reach-random", 3, 8)
    policy = adaptive_policy(params)
    episodes = run_episodes(params, policy, targets, **kwargs)
    true = np.array([p.noload_speed for p in kwargs["physics"]])
    speeds = policy.speed.reshape(params.n_robots, -1)  # robot i's, block i of its minds
    assert np.all(np.abs(speeds / true - 1) < 0.1), speeds / true
    assert episodes.success.sum() >= 7 and not episodes.broken.any()


def test_the_bounds_are_reference_rows_beside_the_oracle_not_team_members():
    rows = ladder.default_rows()
    assert rows[-3:] == ("bound", "bound-adaptive", "oracle")
    assert not {"bound", "bound-adaptive"} & set(faults.METHODS)
    with pytest.raises(CableMJError, match="reference"):
        parse_team("bound,gfs,gfs", 3)
    assert methods.get("bound").kind == methods.get("bound-adaptive").kind == methods.DECENTRALISED


def _briefed_wrong(params, field: str, factor: float):
    """The known-physics bound told each episode's physics with ``field`` off by ``factor``."""
    policy = bound_policy(params)
    brief = policy.brief

    def wrong(briefing):
        brief(
            dataclasses.replace(
                briefing, physics=[p.replace(**{field: getattr(p, field) * factor}) for p in briefing.physics]
            )
        )

    policy.brief = wrong
    return policy


def test_the_law_needs_the_motor_speed_not_the_mass_or_the_stiffness():
    """Why the adaptive bound measures its motor and assumes the rest: told a mass 1.5x or a
    stiffness 10 % off, the known-physics bound still holds every episode; told a motor 20 % fast,
    it loses some (a slow motor creeps to its tension for tens of seconds)."""
    params, targets, kwargs = _level("reach-random", 3, 12)
    physics = {"physics": kwargs["physics"]}  # no noise, no delay: the model error alone
    for field, factor in (("mass", 1.5), ("stiffness", 0.9)):
        assert run_episodes(params, _briefed_wrong(params, field, factor), targets, **physics).success.all()
    assert not run_episodes(params, _briefed_wrong(params, "noload_speed", 1.2), targets, **physics).success.all()
