"""``cable-mj evaluate`` on every task and method it offers, and the same numbers from the same
command: every draw comes from a stated seed."""

from __future__ import annotations

import json

import pytest

from cable_mj import cli, methods
from cable_mj.envs.tasks import TASKS


def evaluate(tmp_path, *argv, name="out.json") -> dict:
    out = tmp_path / name
    assert cli.main(["evaluate", *argv, "--backend", "twin", "--json", str(out)]) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("task", sorted(TASKS))
def test_every_method_runs_on_every_task(task, tmp_path, capsys):
    """A smoke run of each (method, task) pair the command offers, on 2 episodes."""
    for method in methods.names():
        report = evaluate(tmp_path, "--method", method, "--robots", "5", "--task", task, "--episodes", "2")
        assert report["n"] == 2 and report["task"] == task and len(report["episodes"]) == 2
        assert (report["tracking"] is not None) == bool(TASKS[task].paths)


def test_track_reports_its_tracking_figures(tmp_path, capsys):
    report = evaluate(tmp_path, "--method", "gfs-shared", "--robots", "5", "--task", "track", "--episodes", "3")
    tracking = report["tracking"]
    assert tracking["n"] == 3 and 0 <= tracking["mean_inside_fraction"] <= 1 and tracking["mean_rms_error_m"] > 0
    assert all(row["rms_error_m"] > 0 and "draw" in row for row in report["episodes"])
    assert "tracking: RMS error" in capsys.readouterr().out


def test_given_targets_the_noise_is_still_seeded(tmp_path, capsys):
    """The bug this pins: with --targets, the sensor noise came from an unseeded generator."""
    targets = tmp_path / "t.json"
    targets.write_text(json.dumps([[0.1, 0.05], [-0.1, 0.0], [0.0, -0.1], [0.05, 0.1]]))
    args = ("--method", "baseline", "--robots", "3", "--task", "reach-noisy", "--targets", str(targets))
    first, second = (evaluate(tmp_path, *args, name=f"{k}.json") for k in "ab")
    assert first["episodes"] == second["episodes"] and first["noise_seed"] == second["noise_seed"] is not None
    third, again = (evaluate(tmp_path, *args, "--seed", "5", name=f"{k}.json") for k in "cd")
    assert third["seed"] == 5 and third["noise_seed"] == 5 and third["episodes"] == again["episodes"]
    assert [e["draw"] for e in third["episodes"]] != [e["draw"] for e in first["episodes"]]


@pytest.mark.parametrize("task", ["reach-heavy", "reach-random"])
def test_the_first_episodes_are_those_of_the_full_run(task, tmp_path, capsys):
    """Same targets and physics; without sensor noise the same episodes to the bit (the noise
    comes from one generator for the batch, so a batch of 7 draws other noise than one of 100)."""
    args = ("--method", "baseline", "--robots", "3", "--task", task)
    full = evaluate(tmp_path, *args, name="full.json")["episodes"][:7]
    head = evaluate(tmp_path, *args, "--episodes", "7", name="head.json")["episodes"]
    assert [(e["target"], e["draw"]) for e in head] == [(e["target"], e["draw"]) for e in full]
    if "noise" not in full[0]["draw"]:
        assert head == full


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seed", "-1"], "--seed must be >= 0"),
        (["--episodes", "0"], "--episodes must lie in"),
        (["--task", "track", "--targets", "t.json"], "moving targets"),
    ],
)
def test_bad_options_are_one_line_errors(argv, message, capsys):
    assert cli.main(["evaluate", "--method", "baseline", "--robots", "3", "--backend", "twin", *argv]) == 2
    assert message in capsys.readouterr().err
