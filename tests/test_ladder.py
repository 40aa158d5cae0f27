"""The ladder measurement: one cell is run_episodes on the level's standard episodes."""

from __future__ import annotations

import json

import pytest

from cable_mj.cli import main
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes, summarize
from cable_mj.envs.tasks import get_task, standard_episodes
from cable_mj.errors import CableMJError
from cable_mj.reports import ladder


def test_a_cell_scores_the_levels_standard_episodes():
    cell = ladder.measure("baseline", "reach-noisy", 3, count=3)
    task = get_task("reach-noisy")
    params = task.params(n_robots=3)
    targets, draw = standard_episodes(task, params, "test", 3)
    expected = summarize(run_episodes(params, baseline_policy(params), targets, **draw.episode_kwargs()))
    assert {k: cell[k] for k in expected} == expected


def test_the_table_shows_arrival_as_a_ratio_to_the_oracle(tmp_path, capsys):
    out = tmp_path / "ladder.json"
    assert (
        main(
            [
                "ladder",
                "--methods",
                "knowledge-seed",
                "oracle",
                "--levels",
                "reach-heavy",
                "--robots",
                "3",
                "--count",
                "2",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    rows = json.loads(out.read_text())
    assert [r["method"] for r in rows] == ["knowledge-seed", "oracle"] and rows[1]["arrival_vs_oracle"] == 1.0
    assert rows[1]["successes"] == 2
    text = capsys.readouterr().out
    assert "| oracle | 2/2" in text and "x1.00" in text and "energy J" in text


def test_bad_arguments_exit_2(tmp_path, capsys):
    assert main(["ladder", "--count", "0"]) == 2
    (tmp_path / "a_file").write_text("")
    assert (
        main(["ladder", "--json", str(tmp_path / "a_file" / "x.json"), "--count", "1"]) == 2
    )  # checked before the compute
    assert capsys.readouterr().err.startswith("cable-mj ladder: error:")


def test_rows_name_the_controller_of_each_cell(monkeypatch, tmp_path):
    """A learned row runs the level's own controller, else the reach-random one, else reach's, and
    the table marks the borrowed ones; METHOD@TASK runs one controller on every level."""
    import shutil

    from cable_mj.io import controller_files as controller_io
    from cable_mj.io.package_data import controllers_dir

    monkeypatch.setattr(controller_io, "SHIPPED_DIR", tmp_path)
    shutil.copy(controllers_dir() / "gfs3.json", tmp_path / "gfs3.json")
    shutil.copy(controllers_dir() / "gfs3.json", tmp_path / "gfs3-reach-heavy.json")
    assert ladder.cell_controller("gfs", "reach-heavy", 3) == ("gfs3-reach-heavy.json", "reach-heavy")
    assert ladder.cell_controller("gfs", "reach-fast", 3) == ("gfs3.json", "reach")
    assert ladder.cell_controller("gfs@reach-heavy", "reach", 3) == ("gfs3-reach-heavy.json", "reach-heavy")
    assert ladder.cell_controller("oracle", "reach", 3) == (None, None)
    rows = ladder.ladder(["gfs", "gfs@reach-heavy"], ["reach-fast", "reach-heavy"], (3,), count=1, progress=False)
    assert [r["controller"] for r in rows] == [
        "gfs3.json",
        "gfs3-reach-heavy.json",
        "gfs3-reach-heavy.json",
        "gfs3-reach-heavy.json",
    ]
    text = ladder.markdown(rows)
    assert "| gfs | 0/1‡" in text or "| gfs | 1/1‡" in text
    assert "‡ the one trained on reach" in text
    for bad in ("sac", "oracle@reach", "gfs@nowhere"):
        with pytest.raises(CableMJError):
            ladder.parse_row(bad)
