"""The command line: every training setting is an option generated from its config dataclass,
per-team defaults come from the configs, --set reaches every physical parameter and is recorded."""

import dataclasses
import json
import os
import subprocess
import sys

import pytest

from cable_mj import cli
from cable_mj.commands.options import config_settings, field_help, params_from_args
from cable_mj.errors import CableMJError
from cable_mj.methods.gfs import ga as gfs
from cable_mj.methods.qlearn import learner as qlearning


@pytest.mark.parametrize("method, cls", [("gfs", gfs.GAConfig), ("qlearn", qlearning.QConfig)])
def test_every_config_field_is_an_option_with_help(method, cls):
    parser = cli.build_parser()
    sub = parser._subparsers._group_actions[0].choices["train"]._subparsers._group_actions[0].choices[method]
    options = {a.dest: a for a in sub._actions}
    notes = field_help(cls)
    for f in dataclasses.fields(cls):
        assert f.name in options, f"--{f.name.replace('_', '-')} missing"
        assert notes.get(f.name), f"{cls.__name__}.{f.name} has no #: comment for its help"


def test_options_parse_into_the_config():
    args = cli.build_parser().parse_args(
        [
            "train",
            "qlearn",
            "--robots",
            "5",
            "--slew",
            "none",
            "--volt-offsets",
            "-1",
            "0",
            "1",
            "--variant",
            "hysteretic",
            "--alpha",
            "0.02",
        ]
    )
    cfg = qlearning.QConfig.for_team(5, **config_settings(qlearning.QConfig, args))
    assert cfg.slew is None and cfg.volt_offsets == (-1.0, 0.0, 1.0) and cfg.variant == "hysteretic"
    assert cfg.alpha == 0.02 and cfg.episodes == 20000  # the 5-robot default, not given
    args = cli.build_parser().parse_args(["train", "gfs", "--robots", "5", "--shared", "--tournament", "4"])
    cfg = gfs.GAConfig.for_team(**config_settings(gfs.GAConfig, args))
    assert cfg.shared and cfg.tournament == 4 and cfg.scenarios == 12 and cfg.robots == 5


def test_per_team_defaults_live_on_the_configs():
    assert gfs.GAConfig.for_team(3).scenarios == 20 and gfs.GAConfig.for_team(5).scenarios == 12
    assert qlearning.QConfig.for_team(3).episodes == 5000 and qlearning.QConfig.for_team(7).episodes == 20000
    assert gfs.GAConfig.for_team(5, scenarios=3).scenarios == 3


def test_set_overrides_any_parameter_and_refuses_the_rest():
    p = params_from_args(4, ["stiffness=80", "robot_positions=[[0,0.5],[-0.5,0],[0,-0.5],[0.5,0]]"])
    assert p.stiffness == 80.0 and p.n_robots == 4 and p.robot_positions[1] == (-0.5, 0.0)
    for bad, message in [
        ("n_robots=4", "--robots"),
        ("mass", "KEY=VALUE"),
        ("colour=red", "unknown parameter"),
        ("robot_positions=[[0,0.5],[-0.5,0],[0.5,0]]", "--robots is 4"),
    ]:
        with pytest.raises(CableMJError, match=message):
            params_from_args(4, [bad])


def test_training_records_set_overrides_and_writes_under_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert (
        cli.main(
            [
                "train",
                "gfs",
                "--population",
                "4",
                "--scenarios",
                "1",
                "--validation",
                "1",
                "--generations",
                "1",
                "--set",
                "episode_s=0.2",
                "--set",
                "hold_s=0.1",
                "--set",
                "stiffness=90",
            ]
        )
        == 0
    )
    meta = json.loads((tmp_path / "runs" / "gfs3.json").read_text())["metadata"]
    assert meta["params"] == {"n_robots": 3, "stiffness": 90.0, "episode_s": 0.2, "hold_s": 0.1}
    assert meta["schema"] == "cable_mj.training" and meta["method"] == "gfs" and meta["config"]["population"] == 4
    assert (tmp_path / "runs" / "gfs3.ckpt.npz").exists()


def test_the_description_is_a_whole_sentence():
    description = cli.build_parser().description
    assert description.endswith(".") and "N robots" in description


def test_usage_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.build_parser().parse_args(["evaluate", "--robots", "x", "--method", "gfs"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid int value" in err


def test_render_help_shows_defaults(capsys):
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["render", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 30)" in text and "(default: 640)" in text and "(default: top)" in text


@pytest.mark.parametrize("backend, words", [("bogus", "is not an OpenGL backend"), ("glfw", "DISPLAY is not set")])
def test_a_gl_backend_that_cannot_render_is_one_line(tmp_path, backend, words):
    """A bad MUJOCO_GL must not break `import mujoco` for every command, and render says why it
    cannot draw before it simulates (a real process: the backend is fixed at import)."""
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"} | {"MUJOCO_GL": backend}
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "cable_mj.cli",
            "render",
            "--target",
            "0",
            "0",
            "--seconds",
            "0.1",
            "--out",
            str(tmp_path / "v.mp4"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and words in run.stderr
    assert list(tmp_path.iterdir()) == []


def test_train_and_evaluate_check_their_arguments_before_the_heavy_imports():
    """Building the parser and refusing a bad --out imports neither numba, torch nor Ray, so a bad
    path is reported at once (benchmarks time it; here: what is imported)."""
    code = (
        "import sys; from cable_mj import cli; "
        "codes = [cli.main(['train', 'ppo', '--out', '/dev/full/x.json']), cli.main(['train', 'gfs', '--out', 'x.txt']), "
        "cli.main(['evaluate', '--method', 'gfs', '--robots', '3', '--json', '/dev/full/x.json'])]; "
        "print(codes, sorted(m for m in ('torch', 'numba', 'ray') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split("\n")[0] == "[2, 2, 2] []"


def test_the_evaluate_backend_names_are_the_backends():
    from cable_mj.commands.options import BACKEND_NAMES
    from cable_mj.physics.backends import BACKENDS

    assert BACKEND_NAMES == tuple(BACKENDS)
