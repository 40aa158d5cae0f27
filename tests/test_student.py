"""The student: a robot's memory of its own past (methods/memory.py), the oracle as its
teacher (methods/oracle/planner.py: catch_up_s), and its training (methods/student/imitation.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cable_mj import methods
from cable_mj.cli import main
from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.gymnasium import CableVectorEnv
from cable_mj.envs.observations import OBSERVATION_SETS, REEL_SPEED_SCALE
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import get_task, standard_episodes
from cable_mj.errors import CableMJError
from cable_mj.methods.memory import START, WINDOW, History, feature_count
from cable_mj.methods.motor_fit import CURRENT, SPEED, MotorFit
from cable_mj.methods.oracle.planner import Oracle
from cable_mj.methods.student.config import StudentConfig
from cable_mj.methods.team import MixedTeam, parse_team, team_policy


def _history(rows: int = 2, delay=0) -> History:
    params = get_task("reach-random").params(n_robots=3)
    memory = History(params, rows)
    memory.start(slice(None), np.broadcast_to(delay, rows))
    return memory


def test_a_new_episode_starts_with_a_full_window_of_its_first_observation_and_its_own_past_only():
    memory = _history()
    first = np.tile(np.arange(7, dtype=float) / 10, (2, 1))
    x = memory.observe(first)
    assert x.shape == (2, feature_count()) and np.allclose(x[:, : 7 * WINDOW], np.tile(first, WINDOW))
    memory.command(np.array([3.0, 3.0]))
    second = first + 0.05
    x = memory.observe(second)
    assert np.allclose(x[:, 7 * (WINDOW - 1) : 7 * WINDOW], second) and np.allclose(x[:, :7], first)
    assert np.allclose(x[:, 8 * WINDOW : 8 * WINDOW + len(START)], first[:, START])  # after the commands
    memory.start([1], [0])  # row 1's episode starts again: its past is gone, row 0's stays
    x = memory.observe(second)
    assert np.allclose(x[1, : 7 * WINDOW], np.tile(second[1], WINDOW))
    assert np.allclose(x[0, :7], first[0]) and memory.periods.tolist() == [1, 0]


def test_the_motor_fit_finds_the_back_emf_from_a_robot_own_readings():
    """c = (V - K v) / V_max read through the stated noise: the least-squares K is within 2 %."""
    rng = np.random.default_rng(0)
    v_max, emf = 12.0, np.array([4.8, 48.0, 120.0])  # 2.5, 0.25, 0.1 m/s motors
    fit = MotorFit(np.full(3, v_max))
    for _ in range(60):
        speed = rng.uniform(-1, 1, 3) * v_max / emf * 0.5
        volts = rng.uniform(-v_max, v_max, 3)
        inputs = np.zeros((3, 7))
        inputs[:, SPEED] = (speed + rng.normal(0, 0.002, 3)) / REEL_SPEED_SCALE
        inputs[:, CURRENT] = (volts - emf * speed) / v_max + rng.normal(0, 0.01, 3)
        fit.add(volts, inputs)
    found, error = fit.emf()
    assert np.all(np.abs(found / emf - 1) < 0.02) and np.all(error < 0.02)
    fit.start([0])
    assert fit.emf()[1][0] == np.inf


def test_the_memory_counts_the_voltage_a_delayed_motor_got():
    """With a delay of 2 periods the period just run was at the command of 2 periods before."""
    memory = _history(rows=1, delay=2)
    for volts in (1.0, 2.0, 3.0):
        memory.command(np.array([volts]))
    assert memory.commands[0, -1 - 2] == 1.0


def test_the_teacher_catches_up_in_its_own_time_and_agrees_on_the_plan():
    """Near its plan the teacher's command is the oracle's; with the reels pushed off it, the
    oracle jumps to get back within a period, the teacher moves a share of the way."""
    task = get_task("reach")
    params = task.params(n_robots=3)
    targets = standard_episodes(task, params, "test", 4)[0]
    own, teacher = Oracle(), Oracle(catch_up_s=0.1)
    env = BatchEnv(params, len(targets))
    env.reset(targets)
    for _ in range(20):
        a, b = own(env), teacher(env)
        # a saturated motor's reel lags its plan by microns, where the two laws part by millivolts
        np.testing.assert_allclose(a, b, rtol=0, atol=0.01)
        env.step(a)
    on_plan = own(env)
    way = teacher.reels[:, -1] - teacher.reels[:, 0]
    push = np.random.default_rng(0).normal(size=way.shape)
    push -= (np.einsum("bn,bn->b", push, way) / np.einsum("bn,bn->b", way, way))[:, None] * way
    env.backend.p += 0.002 * (push / np.linalg.norm(push, axis=1, keepdims=True)).T  # 2 mm across the path
    jump, share = (np.linalg.norm(law(env) - on_plan, axis=1) for law in (own, teacher))
    assert np.all(share < 0.5 * jump) and np.all(share > 0)


def test_the_shipped_student_serves_every_level_from_one_file():
    for level in ("reach", "reach-heavy", "reach-random"):
        path, trained_on = methods.controller_for("student", 5, level)
        assert (path.name, trained_on) == ("student-reach-random.json", "reach-random")
    params = get_task("reach-random").params(n_robots=4)  # a team size it was not trained on
    targets, draw = standard_episodes(get_task("reach-random"), params, "test", 4)
    episodes = run_episodes(params, methods.load_policy("student", params), targets, **draw.episode_kwargs())
    assert episodes.success.sum() >= 3


def test_a_student_sits_in_a_mixed_team_beside_controllers_of_the_paper_inputs():
    """Every observation set starts with the paper's four inputs, so a team reads the widest set
    its members do and hands each the first inputs of it that are its own; its stateful members
    are briefed through the team."""
    assert all(s[:4] == OBSERVATION_SETS["paper"] for s in OBSERVATION_SETS.values())
    params = get_task("reach-heavy").params(n_robots=5)
    targets, draw = standard_episodes(get_task("reach-heavy"), params, "test", 4)
    team = team_policy(parse_team("student,student,student,baseline,baseline", 5), params, "reach-heavy")
    assert team.observations == "proprio"
    episodes = run_episodes(params, team, targets, **draw.episode_kwargs())
    assert episodes.arrived.all()


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_under_gymnasium_autoreset_a_stateful_policy_is_briefed_where_episodes_start(mode):
    """The vector env marks the envs whose episode starts (reset, autoreset) in
    ``info["episode_start"]``; briefed there, the student's memory of that env starts afresh."""
    envs = CableVectorEnv(
        2,
        task="reach-random",
        n_robots=3,
        frame="robot",
        observations="proprio",
        autoreset_mode=mode,
        episode_s=0.1,
        hold_s=0.0,
    )
    policy = methods.load_policy("student", envs.params)
    obs, info = envs.reset(seed=3)
    starts = 0
    for _ in range(12):  # 5 periods an episode
        if info.get("episode_start") is not None and info["episode_start"].any():
            rows = np.flatnonzero(info["episode_start"])
            policy.brief(envs.briefing(rows))
            starts += len(rows)
            assert all(c.history.periods[rows].tolist() == [0] * len(rows) for c in policy.controllers)
        obs, _, _, _, info = envs.step(policy(obs))
    assert starts == {"NextStep": 4, "SameStep": 6}[mode]  # next-step resets on the step after the end
    envs.close()


def test_in_a_batch_of_teams_the_student_remembers_every_episode_it_plays():
    """One team per episode (the scorecard's matrix): the student's rows get what a team of
    students alone gives them, its memory fed every period of every episode it was briefed on."""
    params = get_task("reach").params(n_robots=3)
    env = BatchEnv(params, 4, observations="proprio")
    env.reset(standard_episodes(get_task("reach"), params, "test", 4)[0])
    student, alone = (methods.load_policy("student", params) for _ in range(2))
    mixed = MixedTeam([student, methods.load_policy("baseline", params)], [[0, 0, 0], [1, 1, 1], [0, 1, 0], [1, 1, 1]])
    for policy in (mixed, alone):
        policy.brief(env.briefing())
    rng = np.random.default_rng(2)
    for _ in range(5):
        inputs = rng.uniform(-0.2, 0.2, (4, 3, 7))
        got, want = mixed(inputs), alone(inputs)
        # float32 products over another number of rows round differently: microvolts
        np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-4)
        np.testing.assert_allclose(got[2, [0, 2]], want[2, [0, 2]], rtol=0, atol=1e-4)


def test_the_student_needs_its_briefing():
    params = get_task("reach").params(n_robots=3)
    with pytest.raises(CableMJError, match="not briefed"):
        methods.load_policy("student", params)(np.zeros((2, 3, 7)))


def test_validation_ranks_successes_then_the_earlier_arrival():
    from cable_mj.methods.student.imitation import rank

    def val(successes, *arrivals):
        return {"successes": successes, "per_team": {n: {"mean_arrival_s": a} for n, a in zip((3, 5), arrivals)}}

    assert rank(val(100, 1.4, 1.2)) > rank(val(100, 1.5, 1.2)) > rank(val(99, 1.0, 1.0))
    assert rank(val(0, 9.0, 9.0)) > rank(val(0, None, 9.0))  # no arrival at all ranks last


@pytest.mark.parametrize("decay", [0.0, 0.75])
def test_the_network_saved_is_the_running_average_of_the_fitted_weights(decay):
    import torch
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

    from cable_mj.methods.student import imitation

    cfg = StudentConfig(epochs=2, minibatch_size=4, hidden=(3,), average_decay=decay)
    net = imitation.network(cfg)
    average = AveragedModel(net, multi_avg_fn=get_ema_multi_avg_fn(cfg.average_decay))
    optimiser = torch.optim.SGD(net.parameters(), lr=0.5)
    fitted, step = [], optimiser.step

    def step_and_record():
        step()
        fitted.append([w.detach().clone() for w in net.parameters()])

    optimiser.step = step_and_record
    rng = np.random.default_rng(0)
    x = rng.normal(size=(12, feature_count())).astype(np.float32)
    imitation.fit(cfg, net, average, optimiser, x, rng.normal(size=12).astype(np.float32), torch.Generator())
    expected = fitted[0]  # the first step's weights start the average
    for weights in fitted[1:]:
        expected = [decay * e + (1 - decay) * w for e, w in zip(expected, weights)]
    assert len(fitted) == 6
    for got, want in zip(average.module.parameters(), expected):
        torch.testing.assert_close(got.detach(), want)


def test_bad_settings_are_one_line_errors():
    with pytest.raises(CableMJError, match="command_noise"):
        StudentConfig(command_noise=2.0)
    with pytest.raises(CableMJError, match="average_decay"):
        StudentConfig(average_decay=1.5)
    with pytest.raises(CableMJError, match="moves its target"):
        StudentConfig(task="track")
    with pytest.raises(CableMJError, match="robots"):
        StudentConfig(robots=(2,))


def test_the_cli_trains_a_student_that_loads_and_scores(tmp_path, capsys):
    out = tmp_path / "student.json"
    args = ["train", "student", "--iterations", "1", "--episodes", "2", "--val-targets", "2", "--keep-share", "0.05"]
    assert main([*args, "--robots", "3", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["kind"] == "student" and doc["controller"]["observations"] == "proprio"
    assert doc["metadata"]["env_steps"] == 2 * 1000 and len(doc["metadata"]["learning_curve"]) == 1
    capsys.readouterr()
    assert (
        main(
            [
                "evaluate",
                "--method",
                "student",
                "--controller",
                str(out),
                "--robots",
                "3",
                "--episodes",
                "2",
                "--backend",
                "twin",
            ]
        )
        == 0
    )
    assert "student" in capsys.readouterr().out
