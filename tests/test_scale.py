"""The shared controllers on large and irregular teams: the command's rows and table."""

from __future__ import annotations

import json

from cable_mj.cli import main


def test_scale_scores_regular_and_irregular_teams(tmp_path):
    argv = [
        "--methods",
        "gfs-shared",
        "--regular",
        "7",
        "--irregular",
        "4",
        "--n-test",
        "3",
        "--backend",
        "twin",
        "--out",
        str(tmp_path),
    ]
    assert main(["scale", *argv]) == 0
    rows = json.loads((tmp_path / "scale.json").read_text())["rows"]
    assert [(r["layout"], r["n_robots"], r["n"]) for r in rows] == [("regular", 7, 3), ("irregular", 4, 3)]
    assert all(r["successes"] == 3 for r in rows)  # the shared GFS holds these (100/100 at N = 5, 10, 25)
    assert "| gfs-shared | irregular | 4 | twin | 3/3 |" in (tmp_path / "scale.md").read_text()
