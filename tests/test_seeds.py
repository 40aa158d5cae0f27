"""``cable-mj seeds``: one recipe's files over its seeds, scored as the ladder scores the shipped file."""

from __future__ import annotations

import json

import pytest

from cable_mj.cli import main
from cable_mj.io.controller_files import shipped_path
from cable_mj.reports import ladder, seeds

SHARED, FAST = shipped_path("ppo-shared.json"), shipped_path("ppo-shared-reach-fast.json")


def test_each_seed_scores_what_the_ladder_gives_its_file_and_the_cells_hold_the_statistics(tmp_path, capsys):
    out = tmp_path / "seeds.json"
    args = ["seeds", "ppo-shared", str(SHARED), str(FAST), "--levels", "reach", "reach-fast", "--robots", "3"]
    assert main([*args, "--count", "4", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    files = [r["file"] for r in doc["rows"]]
    assert len(doc["rows"]) == 2 * 2 + 2 and files == [str(SHARED)] * 2 + [str(FAST)] * 2 + [None] * 2
    oracle = {r["level"]: r for r in doc["rows"][4:]}
    assert all(r["method"] == "oracle" for r in oracle.values())
    for r in doc["rows"][:4]:  # each seed's pace against the oracle's on the same episodes (None: never arrived)
        pace = r["mean_arrival_s"] and r["mean_arrival_s"] / oracle[r["level"]]["mean_arrival_s"]
        assert r["arrival_vs_oracle"] == (pace and pytest.approx(pace, abs=1e-3))
    shipped = ladder.measure("ppo-shared", "reach-fast", 3, count=4)  # the shipped file the ladder runs there
    assert doc["rows"][3]["successes"] == shipped["successes"]
    assert doc["rows"][3]["mean_arrival_s"] == pytest.approx(shipped["mean_arrival_s"], abs=1e-9)
    for cell in doc["cells"]:
        runs = [r for r in doc["rows"][:4] if (r["n_robots"], r["level"]) == (cell["n_robots"], cell["level"])]
        assert cell["per_seed"] == [r["successes"] for r in runs] and cell["seeds"] == 2
        assert cell["held"] == sum(s >= seeds.HOLD * 4 for s in cell["per_seed"])
        rates = sorted(s / 4 for s in cell["per_seed"])
        assert rates[0] <= cell["iqm"]["low"] <= cell["iqm"]["iqm"] <= cell["iqm"]["high"] <= rates[-1]
        assert cell["arrival_vs_oracle"] == [r["arrival_vs_oracle"] for r in runs]
        paces = sorted(x for x in cell["arrival_vs_oracle"] if x is not None)
        pace = cell["arrival_iqm"]
        assert (pace is None) == (not paces)
        assert not paces or paces[0] <= pace["low"] <= pace["iqm"] <= pace["high"] <= paces[-1]
    for f in doc["files"]:
        paces = [r["arrival_vs_oracle"] for r in doc["rows"] if r["file"] == f["file"]]
        assert f["slowest_vs_oracle"] == max((x for x in paces if x is not None), default=None)
    every = sum(f["held"] == f["cells"] == 2 for f in doc["files"])
    assert f"Files holding every cell: {every} of 2." in capsys.readouterr().out
    assert doc["command"].startswith("cable-mj seeds ppo-shared")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["seeds", "ppo-shared", "nope.json"], "controller file not found: nope.json"),
        (["seeds", "bound", str(SHARED)], "unknown method 'bound' or one without controller files"),
        (["seeds", "ppo-shared", str(SHARED), str(SHARED)], "each file may be given once"),
        (["seeds", "ppo-shared", str(SHARED), "--count", "0"], "--count must be >= 1"),
        (["seeds", "ppo-shared", str(shipped_path("gfs5.json")), "--count", "1"], "holds a 'gfs' controller"),
    ],
)
def test_bad_input_is_a_one_line_error_before_any_cell_runs(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and "cell/s" not in err
