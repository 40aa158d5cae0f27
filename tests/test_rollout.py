"""The closed-loop evaluator: both backends agree, the metrics mean what the contract says, and
``cable-mj evaluate`` reports them (or a one-line error)."""

import json
import shutil

import numpy as np
import pytest

from cable_mj import cli
from cable_mj.envs.batch import BREAK_PENALTY
from cable_mj.envs.policy import DecentralisedPolicy, TeamPolicy, baseline_policy
from cable_mj.envs.rollout import _check_shape, dead_mask, run_episodes, summarize
from cable_mj.envs.target_sets import save_targets, scenario_set
from cable_mj.envs.tasks import TASKS
from cable_mj.errors import CableMJError
from cable_mj.io import controller_files as controller_io
from cable_mj.io.package_data import controllers_dir
from cable_mj.physics.params import CableParams


class Constant:
    """A robot controller that always commands the same voltage."""

    def __init__(self, volts):
        self.volts = volts

    def act(self, inputs):
        return np.full(len(inputs), self.volts)


def constant_policy(n, volts=12.0):
    return DecentralisedPolicy([Constant(volts)] * n)


@pytest.mark.parametrize("n", [3, 5])
def test_backends_agree_on_test_targets(n):
    params = CableParams(n_robots=n)
    targets = scenario_set(params, "test", 20)
    twin = run_episodes(params, baseline_policy(params), targets, backend="twin")
    mj = run_episodes(params, baseline_policy(params), targets, backend="mujoco")
    assert np.mean(twin.success == mj.success) >= 0.98
    assert abs(twin.cost.mean() - mj.cost.mean()) <= 0.01 * mj.cost.mean()
    np.testing.assert_array_equal(twin.arrived, mj.arrived)


@pytest.mark.parametrize("backend", ["twin", "mujoco"])
def test_reeling_in_breaks_cables_and_pays_the_penalty(backend):
    """All motors at +12 V pull symmetrically: the object stays home while every cable stretches
    past 2 m, so the cost is |target| * t_end plus Eqn 2's penalty for the time lost."""
    params = CableParams(n_robots=3)
    target = np.array([[0.1, 0.0]])
    ep = run_episodes(params, constant_policy(3), target, backend=backend, record=True)
    assert ep.broken[0] and not ep.success[0] and not ep.arrived[0]
    assert 1.0 < ep.t_end[0] < params.episode_s
    np.testing.assert_allclose(
        ep.cost[0], 0.1 * ep.t_end[0] + BREAK_PENALTY * (params.episode_s - ep.t_end[0]), rtol=1e-9
    )
    np.testing.assert_allclose(ep.sse[0], 0.1, rtol=1e-9)
    after = ep.trajectories["time"] > ep.t_end[0]
    frozen = ep.trajectories["tension"][0, after]
    assert np.all(frozen == frozen[0])  # the episode stops where the cable broke


def test_baseline_reaches_a_near_centre_target():
    params = CableParams(n_robots=5)
    ep = run_episodes(params, baseline_policy(params), [[0.05, -0.03]])
    assert ep.success[0] and ep.arrived[0] and not ep.broken[0]
    assert 0 < ep.arrival_time[0] <= ep.settling_time[0] <= params.episode_s - params.hold_s
    assert ep.sse[0] <= params.arrival_radius and ep.t_end[0] == params.episode_s
    assert ep.cost[0] < 1.0


def test_trajectories_only_when_recorded():
    params = CableParams(n_robots=3)
    targets = scenario_set(params, "validation", 4)
    assert run_episodes(params, baseline_policy(params), targets).trajectories is None
    traj = run_episodes(params, baseline_policy(params), targets, record=True).trajectories
    s = params.n_control_steps + 1
    assert traj["time"].shape == (s,) and traj["obj_pos"].shape == (4, s, 2) and traj["dist"].shape == (4, s)
    assert traj["volts"].shape == traj["tension"].shape == (4, s, 3)
    np.testing.assert_array_equal(traj["target"], targets)


@pytest.mark.parametrize("backend", ["twin", "mujoco"])
def test_same_inputs_same_results(backend):
    params = CableParams(n_robots=3)
    targets = scenario_set(params, "train", 3)
    a, b = (run_episodes(params, baseline_policy(params), targets, backend=backend) for _ in range(2))
    for field in ("cost", "t_end", "arrival_time", "settling_time", "sse", "success"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_disabled_robots_get_zero_volts():
    params = CableParams(n_robots=5)
    disabled = np.zeros((2, 5), dtype=bool)
    disabled[0, 1] = disabled[1, 3] = True
    volts = run_episodes(
        params, constant_policy(5, 3.0), [[0.0, 0.1], [0.1, 0.0]], dead=disabled, record=True
    ).trajectories["volts"]
    assert np.all(volts.transpose(0, 2, 1)[disabled] == 0.0) and np.all(volts.transpose(0, 2, 1)[~disabled] == 3.0)


def test_per_episode_layouts_match_single_layout_runs():
    params = CableParams(n_robots=3)
    skewed = params.replace(robot_positions=((0.0, 0.6), (-0.5, -0.3), (0.45, -0.25)))
    robots = np.stack([params.robots, skewed.robots])
    targets = np.array([[0.05, 0.05], [0.05, 0.05]])
    both = run_episodes(params, baseline_policy(params), targets, layouts=robots)
    for row, layout in enumerate((params, skewed)):
        alone = run_episodes(layout, baseline_policy(layout), targets[row : row + 1])
        # an explicit regular layout's home is a geometric median within 1e-16 of the origin
        np.testing.assert_allclose(both.cost[row], alone.cost[0], rtol=1e-9)
        assert both.success[row] == alone.success[0]
    mj = run_episodes(params, baseline_policy(params), targets, layouts=robots, backend="mujoco")
    np.testing.assert_allclose(mj.cost, both.cost, rtol=1e-6)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"targets": [[0.45, 0.0]]}, "outside the 3-robot workspace"),
        ({"targets": [0.1, 0.2, 0.3]}, "targets must be"),
        ({"backend": "bullet"}, "unknown backend"),
        ({"layouts": np.zeros((1, 4, 2))}, "layouts must have shape"),
        ({"dead": np.zeros((1, 3))}, "dead must be a boolean array"),
        ({"policy": constant_policy(3, np.nan)}, "NaN"),
    ],
)
def test_bad_input_is_a_one_line_error(kwargs, message):
    params = CableParams(n_robots=3)
    args = {"policy": baseline_policy(params), "targets": [[0.1, 0.0]], **kwargs}
    with pytest.raises(CableMJError, match=message) as err:
        run_episodes(params, args.pop("policy"), args.pop("targets"), **args)
    assert "\n" not in str(err.value)


def test_cli_evaluate_writes_json(tmp_path, capsys):
    params = CableParams(n_robots=3)
    save_targets(tmp_path / "t.json", scenario_set(params, "test", 3))
    out = tmp_path / "eval.json"
    rc = cli.main(
        [
            "evaluate",
            "--method",
            "baseline",
            "--robots",
            "3",
            "--targets",
            str(tmp_path / "t.json"),
            "--backend",
            "twin",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    report = json.loads(out.read_text())
    for key in (
        "method",
        "n_robots",
        "backend",
        "n",
        "successes",
        "arrivals",
        "mean_arrival_s",
        "max_arrival_s",
        "mean_cost",
        "mean_sse_m",
        "max_sse_m",
        "wall_s",
    ):
        assert key in report
    assert report["n"] == len(report["episodes"]) == 3
    assert set(report["episodes"][0]) >= {
        "target",
        "success",
        "arrived",
        "arrival_s",
        "cost",
        "sse_m",
        "broken",
        "t_end",
        "settling_s",
    }
    stdout = capsys.readouterr().out
    assert stdout.count("\n") == 1 and "3/3 arrive" in stdout


def test_cli_evaluate_task_records_each_episodes_draw(tmp_path, capsys):
    """--task reach-random: the task's physics, delay and noise drawn per episode and written in
    each JSON row; the oracle (centralised) runs through the same command."""
    params = TASKS["reach-random"].params(n_robots=3)
    save_targets(tmp_path / "t.json", scenario_set(params, "test", 2))
    out = tmp_path / "eval.json"
    assert (
        cli.main(
            [
                "evaluate",
                "--method",
                "oracle",
                "--robots",
                "3",
                "--task",
                "reach-random",
                "--targets",
                str(tmp_path / "t.json"),
                "--backend",
                "twin",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    report = json.loads(out.read_text())
    assert report["task"] == "reach-random" and report["params"]["workspace_scale"] == 0.9
    draws = [row["draw"] for row in report["episodes"]]
    assert set(draws[0]) == {"mass", "noload_speed", "stiffness", "delay", "noise"} and draws[0] != draws[1]
    assert 0.01 <= draws[0]["mass"] <= 0.5 and draws[0]["delay"] in range(4)
    assert "oracle N=3 reach-random (twin)" in capsys.readouterr().out


def test_cli_evaluate_task_falls_back_to_the_reach_controller_and_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(controller_io, "SHIPPED_DIR", tmp_path)
    shutil.copy(controllers_dir() / "gfs3.json", tmp_path / "gfs3.json")
    save_targets(tmp_path / "t.json", scenario_set(CableParams(n_robots=3), "test", 1))
    assert (
        cli.main(
            [
                "evaluate",
                "--method",
                "gfs",
                "--robots",
                "3",
                "--task",
                "reach-heavy",
                "--targets",
                str(tmp_path / "t.json"),
                "--backend",
                "twin",
                "--json",
                str(tmp_path / "e.json"),
            ]
        )
        == 0
    )
    assert "controller: gfs3.json (trained on reach: none shipped for reach-heavy)" in capsys.readouterr().err
    report = json.loads((tmp_path / "e.json").read_text())
    assert report["trained_on"] == "reach" and report["controller"].endswith("gfs3.json")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--robots", "2"], "n_robots must be an integer >= 3"),
        (["--robots", "3", "--disable-robot", "3"], "robot index must be in 0..2"),
        (["--robots", "3", "--method", "gfs"], "no shipped controller"),
    ],
)
def test_cli_evaluate_bad_input(argv, message, capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(controller_io, "SHIPPED_DIR", tmp_path)  # no shipped controllers at all
    argv = ["evaluate", "--method", "baseline", "--backend", "twin", *argv]
    if argv.count("--method") > 1:
        del argv[1:3]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_summary_counts():
    params = CableParams(n_robots=3)
    ep = run_episodes(params, constant_policy(3), [[0.1, 0.0], [0.0, 0.1]])
    s = summarize(ep)
    assert s["n"] == 2 and s["broken"] == 2 and s["successes"] == s["arrivals"] == 0
    assert s["mean_arrival_s"] is None and s["mean_cost"] > BREAK_PENALTY


@pytest.mark.parametrize("robot", [-1, 5, 6, 2.0, True, "1"])
def test_dead_mask_refuses_indices_outside_the_team(robot):
    with pytest.raises(CableMJError, match=r"disabled robot .*: robot index must be in 0\.\.4"):
        dead_mask(5, [robot], 3)
    with pytest.raises(CableMJError, match=r"must be in 0\.\.3"):
        dead_mask(4, [robot if robot != 5 else 4], 3)
    mask = dead_mask(5, [0, 4], 3)
    assert mask.shape == (3, 5) and mask[:, [0, 4]].all() and not mask[:, 1:4].any()


@pytest.mark.parametrize(
    "targets, message",
    [
        ([[0.1, 0.0, 0.0]], "got shape"),
        ([[0.1], [0.2]], "got shape"),
        ([0.1, 0.0], "got shape"),
        (np.zeros((1, 2, 2)), "got shape"),
        (np.zeros((0, 2)), "got shape"),
        ([["a", "b"]], "array of \\[x, y\\] numbers"),
        ([[0.1], [0.1, 0.2]], "array of \\[x, y\\] numbers"),
    ],
)
def test_targets_must_be_a_non_empty_b_by_2_array(targets, message):
    with pytest.raises(CableMJError, match=message):
        _check_shape(targets)
    assert _check_shape([[0.1, -0.2]]).shape == (1, 2)


def test_a_policy_without_the_evaluators_attributes_is_named_in_one_line():
    params = CableParams(n_robots=3).with_episode(0.2)
    with pytest.raises(CableMJError, match="has no attribute 'frame'"):
        run_episodes(params, lambda inputs: np.zeros(inputs.shape[:2]), [[0.05, 0.0]])
    with pytest.raises(CableMJError, match="not callable"):
        run_episodes(params, object(), [[0.05, 0.0]])


def test_team_policy_reads_the_whole_team_and_is_labelled_centralised():
    params = CableParams(n_robots=3).with_episode(0.2)
    seen = []
    policy = TeamPolicy(
        lambda inputs: seen.append(inputs.shape) or np.full(inputs.shape[:2], params.hold_voltage), params.n_robots
    )
    episodes = run_episodes(params, policy, [[0.05, 0.0], [0.0, 0.05]])
    assert policy.label == "centralised" and seen[0] == (2, 3, 4) and len(episodes.cost) == 2
    with pytest.raises(CableMJError, match="returned voltages of shape"):
        run_episodes(params, TeamPolicy(lambda inputs: np.zeros(3), 3), [[0.05, 0.0]])
