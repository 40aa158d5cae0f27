"""``cable-mj study --compare``: which cells of a study moved against an earlier one."""

from __future__ import annotations

import json

import pytest

from cable_mj.errors import CableMJError
from cable_mj.reports.compare import compare, load_results, report


def _study(rows: list[dict]) -> dict:
    return {"comparison": rows}


def _row(method: str, n: int, successes: int, cost: float) -> dict:
    return {"method": method, "n_robots": n, "successes": successes, "mean_cost": cost}


def test_counts_move_exactly_and_floats_beyond_the_physics_agreement():
    old = _study([_row("gfs", 3, 100, 0.5), _row("ppo", 3, 98, 0.4)])
    new = _study([_row("gfs", 3, 99, 0.5 * (1 + 1e-12)), _row("ppo", 3, 98, 0.41)])
    diff = compare(old, new)
    assert [(c["cell"], c["change"]) for c in diff["counts"]] == [("comparison[method=gfs, n_robots=3].successes", -1)]
    assert [c["cell"] for c in diff["floats"]] == ["comparison[method=ppo, n_robots=3].mean_cost"]
    assert report(diff).startswith("compared 8 cells: 2 moved (1 counts, 1 floats")


def test_a_row_added_to_a_table_moves_no_other_row():
    old = _study([_row("gfs", 3, 100, 0.5), _row("oracle", 3, 100, 0.3)])
    new = _study([_row("gfs", 3, 100, 0.5), _row("bound", 3, 100, 0.3), _row("oracle", 3, 100, 0.3)])
    diff = compare(old, new)
    assert diff["counts"] == diff["floats"] == diff["other"] == diff["only_old"] == []
    assert diff["only_new"] == [
        f"comparison[method=bound, n_robots=3].{k}" for k in ("mean_cost", "method", "n_robots", "successes")
    ]


def test_rows_with_the_same_identity_are_numbered_in_order():
    old = _study([_row("gfs", 3, 100, 0.5), _row("gfs", 3, 90, 0.5)])
    new = _study([_row("gfs", 3, 100, 0.5), _row("gfs", 3, 91, 0.5)])
    assert [c["cell"] for c in compare(old, new)["counts"]] == ["comparison[method=gfs, n_robots=3 #2].successes"]


def test_a_file_that_is_not_a_study_is_a_one_line_error(tmp_path):
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"rows": []}))
    with pytest.raises(CableMJError, match="not a study.json"):
        load_results(path)
