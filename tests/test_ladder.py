"""The ladder measurement: one cell is run_episodes on the level's standard episodes."""

from __future__ import annotations

import json

from cable_mj import ladder
from cable_mj.policy import baseline_policy
from cable_mj.rollout import run_episodes, summarize
from cable_mj.tasks import get_task, standard_episodes


def test_a_cell_scores_the_levels_standard_episodes():
    cell = ladder.measure("baseline", "reach-noisy", 3, count=3)
    task = get_task("reach-noisy")
    params = task.params(n_robots=3)
    targets, draw = standard_episodes(task, params, "test", 3)
    expected = summarize(run_episodes(params, baseline_policy(params), targets, **draw.episode_kwargs()))
    assert {k: cell[k] for k in expected} == expected


def test_the_table_shows_arrival_as_a_ratio_to_the_oracle(tmp_path, capsys):
    out = tmp_path / "ladder.json"
    assert ladder.main(["--methods", "seed", "oracle", "--levels", "reach-heavy", "--robots", "3", "--count", "2",
                        "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [r["method"] for r in rows] == ["seed", "oracle"] and rows[1]["arrival_vs_oracle"] == 1.0
    assert rows[1]["successes"] == 2
    text = capsys.readouterr().out
    assert "| oracle | 2/2" in text and "x1.00" in text and "energy J" in text


def test_bad_arguments_exit_2(tmp_path, capsys):
    assert ladder.main(["--count", "0"]) == 2
    (tmp_path / "a_file").write_text("")
    assert ladder.main(["--json", str(tmp_path / "a_file" / "x.json"), "--count", "1"]) == 2  # checked before the compute
    assert capsys.readouterr().err.startswith("error:")
