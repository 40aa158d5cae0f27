"""Mid-episode perturbations (issue 23): each changes the trajectory at its time and not before,
the draws are seeded, the MuJoCo backend refuses what it does not model in one line; a mixed
team hands each robot its own controller's output, and a team of one method spelled out robot
by robot scores exactly what the method does."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cable_mj import cli
from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.perturbations import NEVER, PERTURBATIONS, Faults, draw_faults, failing_from
from cable_mj.envs.policy import DecentralisedPolicy, baseline_policy
from cable_mj.envs.rollout import run_episodes, summarize_recovery
from cable_mj.errors import CableMJError
from cable_mj.methods.team import MixedTeam, parse_team
from cable_mj.physics.params import CableParams

P3 = CableParams(n_robots=3, episode_s=2.0)
TARGETS = [[0.1, 0.05], [-0.05, 0.1]]
AT = 40  # the fault's control period (0.8 s)


def _one(kind: str) -> Faults:
    f = Faults.none(2, 3)
    if kind == "motor":
        f.motor_off[:, 1] = AT
    elif kind == "snap":
        f.snap[:, 1] = AT
    elif kind == "push":
        f.push_at[:], f.impulse[:] = AT, [0.005, -0.003]
    elif kind == "payload":
        f.payload_at[:], f.payload_kg[:] = AT, 0.01
    else:
        f.freeze_from[:, 0], f.freeze_to[:, 0] = AT, AT + 10
    return f


@pytest.mark.parametrize("kind", ["motor", "snap", "push", "payload", "dropout"])
def test_a_fault_changes_the_trajectory_at_its_time_and_not_before(kind):
    policy = baseline_policy(P3)
    calm = run_episodes(P3, policy, TARGETS, record=True).trajectories
    hit = run_episodes(P3, policy, TARGETS, record=True, faults=_one(kind))
    traj = hit.trajectories
    np.testing.assert_array_equal(traj["qpos"][:, : AT + 1], calm["qpos"][:, : AT + 1])
    # the push and the landing act on the velocity first; a dropout on the next command
    later = slice(AT + 2, AT + 12)
    assert np.abs(traj["qpos"][:, later] - calm["qpos"][:, later]).max() > 1e-9
    assert np.all(~np.isnan(hit.recovery_s))  # struck: a recovery time (inf if never back)


def test_a_snapped_cable_pulls_no_more_and_a_dead_motor_gets_zero_volts():
    traj = run_episodes(P3, baseline_policy(P3), TARGETS, record=True, faults=_one("snap")).trajectories
    assert (traj["tension"][:, AT + 1 :, 1] == 0).all() and (traj["tension"][:, AT + 1 :, 0] > 0).all()
    traj = run_episodes(P3, baseline_policy(P3), TARGETS, record=True, faults=_one("motor")).trajectories
    assert (traj["volts"][:, AT:, 1] == 0).all() and (traj["volts"][:, :AT, 1] != 0).all()


def test_failing_from_zero_is_the_old_dead_mask():
    dead = np.array([[False, True, False]] * 2)
    old = run_episodes(P3, baseline_policy(P3), TARGETS, dead=dead)
    new = run_episodes(P3, baseline_policy(P3), TARGETS, faults=failing_from(dead, 0.0, P3))
    np.testing.assert_array_equal(old.cost, new.cost)
    assert summarize_recovery(old)["faulted"] == 2  # struck from t = 0: recovery is the settling time
    np.testing.assert_allclose(old.recovery_s[old.success], old.settling_time[old.success])


def test_without_faults_nothing_changes_and_nothing_is_struck():
    a = run_episodes(P3, baseline_policy(P3), TARGETS)
    b = run_episodes(P3, baseline_policy(P3), TARGETS, faults=Faults.none(2, 3))
    np.testing.assert_array_equal(a.cost, b.cost)
    assert np.isnan(b.recovery_s).all()


@pytest.mark.parametrize("name", sorted(PERTURBATIONS))
def test_the_draws_are_seeded_and_within_their_stated_window(name):
    p5 = CableParams(n_robots=5)
    a, b, c = draw_faults(name, p5, 50), draw_faults(name, p5, 50), draw_faults(name, p5, 50, seed=1)
    assert a.records(p5.control_period) == b.records(p5.control_period)
    assert a.records(p5.control_period) != c.records(p5.control_period)
    onset = a.onset * p5.control_period
    assert ((1.0 <= onset) & (onset <= 10.0)).all()
    assert PERTURBATIONS[name].why


def test_mujoco_refuses_a_snap_in_one_line():
    env = BatchEnv(P3, 2, backend="mujoco")
    with pytest.raises(CableMJError, match="does not model a cable snap"):
        env.reset(TARGETS, faults=_one("snap"))
    env.close()


class _Constant:
    """A controller that answers ``volts`` and remembers the rows it was handed."""

    def __init__(self, volts: float):
        self.volts, self.seen = volts, []

    def act(self, inputs):
        self.seen.append(inputs.copy())
        return np.full(len(inputs), self.volts)


def test_a_mixed_team_hands_each_robot_its_own_controller_and_row():
    a = DecentralisedPolicy([_Constant(1.0), _Constant(2.0), _Constant(3.0)], frame="world")
    b = DecentralisedPolicy([_Constant(-1.0), _Constant(-2.0), _Constant(-3.0)], frame="robot")
    team = MixedTeam([a, b], [0, 1, 0])
    assert list(team.frame) == ["world", "robot", "world"]
    inputs = np.random.default_rng(0).uniform(-1, 1, (4, 3, 4))
    np.testing.assert_array_equal(team(inputs), [[1.0, -2.0, 3.0]] * 4)
    np.testing.assert_array_equal(b.controllers[1].seen[0], inputs[:, 1])
    per_row = MixedTeam([a, b], [[0, 0, 0], [1, 1, 1], [0, 1, 1], [1, 0, 0]])
    np.testing.assert_array_equal(per_row(inputs), [[1, 2, 3], [-1, -2, -3], [1, -2, -3], [-1, 2, 3]])
    with pytest.raises(CableMJError, match="team of 4 episodes got 5 input rows"):
        per_row(np.zeros((5, 3, 4)))


def test_a_mixed_team_sees_each_robot_in_its_own_frame():
    world, robot = BatchEnv(P3, 2, frame="world"), BatchEnv(P3, 2, frame="robot")
    mixed = BatchEnv(P3, 2, frame=("robot", "world", "robot"))
    volts = np.full((2, 3), 3.0)
    for env in (world, robot, mixed):
        env.reset(TARGETS)
        for _ in range(5):
            obs, *_ = env.step(volts)
        env.last = obs
    np.testing.assert_array_equal(mixed.last[:, [0, 2]], robot.last[:, [0, 2]])
    np.testing.assert_array_equal(mixed.last[:, 1], world.last[:, 1])


@pytest.mark.parametrize(
    "spec, message", [("gfs,gfs", "names 2 robots"), ("gfs,oracle,gfs", "centralised"), ("gfs,nope,gfs", "unknown")]
)
def test_bad_teams_are_one_line_errors(spec, message):
    with pytest.raises(CableMJError, match=message):
        parse_team(spec, 3)


def _evaluate(tmp_path, name, *argv) -> dict:
    out = tmp_path / name
    assert (
        cli.main(["evaluate", *argv, "--robots", "5", "--backend", "twin", "--episodes", "12", "--json", str(out)]) == 0
    )
    return json.loads(out.read_text())


def test_a_team_of_one_method_spelled_out_scores_exactly_the_method(tmp_path, capsys):
    method = _evaluate(tmp_path, "m.json", "--method", "gfs", "--fault", "push")
    team = _evaluate(tmp_path, "t.json", "--team", "gfs,gfs,gfs,gfs,gfs", "--fault", "push")
    assert team["episodes"] == method["episodes"]
    assert team["successes"] == method["successes"] and team["faulted"] == 12
    assert method["episodes"][0]["fault"]["push"]["at_s"] > 0


def test_evaluate_refuses_a_team_with_a_method_and_a_snap_on_mujoco(capsys):
    assert cli.main(["evaluate", "--method", "gfs", "--team", "gfs,gfs,gfs", "--robots", "3"]) == 2
    assert "--method or --team" in capsys.readouterr().err
    assert (
        cli.main(["evaluate", "--method", "baseline", "--robots", "3", "--fault", "cable-snaps", "--episodes", "1"])
        == 2
    )
    assert "does not model a cable snap" in capsys.readouterr().err


def test_the_scorecard_batch_scores_each_team_as_if_it_ran_alone():
    """Rows of the one-batch card and matrix are independent: each cell is the team run alone."""
    from cable_mj.envs.target_sets import scenario_set
    from cable_mj.methods import load_policy
    from cable_mj.methods.team import team_policy
    from cable_mj.reports.faults import CONDITIONS, mixed_matrix, scorecard

    card = scorecard((3,), ("baseline",), n_test=3)
    assert [(r["method"], r["condition"]) for r in card] == [(m, c) for m in ("baseline", "oracle") for c in CONDITIONS]
    p3 = CableParams(n_robots=3)
    targets = scenario_set(p3, "test", 3)
    alone = run_episodes(p3, load_policy("baseline", p3), targets, faults=draw_faults("push", p3, 3))
    assert card[CONDITIONS.index("push")]["successes"] == int(alone.success.sum())
    matrix = mixed_matrix(("baseline", "knowledge-seed"), n_test=3)
    assert [(r["three"], r["two"]) for r in matrix] == [("baseline", "knowledge-seed"), ("knowledge-seed", "baseline")]
    p5 = CableParams(n_robots=5)
    team = team_policy([("knowledge-seed", None)] * 3 + [("baseline", None)] * 2, p5)
    alone = run_episodes(p5, team, scenario_set(p5, "test", 3))
    assert matrix[1]["successes"] == int(alone.success.sum())


def test_the_scorecard_command_checks_its_arguments_first(tmp_path, capsys):
    assert cli.main(["faults", "--out", str(tmp_path), "--episodes", "0"]) == 2
    assert "--episodes must lie in 1..100" in capsys.readouterr().err


def test_the_gymnasium_envs_draw_a_fault_per_episode():
    from cable_mj.envs.gymnasium import CableEnv, CableVectorEnv

    env = CableEnv(n_robots=3, fault="push")
    env.reset(seed=0)
    first = env._teams.batch.faults.push_at.copy()
    env.reset(seed=0)
    assert (env._teams.batch.faults.push_at == first).all() and (first < NEVER).all()
    envs = CableVectorEnv(num_envs=4, n_robots=3, fault="motor-fails")
    envs.reset(seed=1)
    assert ((envs._teams.batch.faults.motor_off < NEVER).sum(axis=1) == 1).all()
    with pytest.raises(CableMJError, match="unknown perturbation"):
        CableEnv(n_robots=3, fault="meteor")


def test_frozen_inputs_stay_frozen_through_another_rows_reset():
    env = BatchEnv(P3, 2)
    f = Faults.none(2, 3)
    f.freeze_from[0, 0], f.freeze_to[0, 0] = 2, 20
    env.reset(TARGETS, faults=f)
    volts = np.full((2, 3), 3.0)
    for _ in range(2):
        held, *_ = env.step(volts)
    for _ in range(3):
        obs, *_ = env.step(volts)
    obs = env.reset(TARGETS, mask=np.array([False, True]))
    np.testing.assert_array_equal(obs[0, 0], held[0, 0])
    assert (obs[0, 1] != held[0, 1]).any()
