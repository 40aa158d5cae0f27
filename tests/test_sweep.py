"""A tiny sweep on the embedded Ray cluster: every run's files, the report, and a restart that
skips what is done."""

from __future__ import annotations

import json

import pytest

from cable_mj import sweep
from cable_mj.errors import CableMJError

ray = pytest.importorskip("ray")


def test_wilson_interval():
    low, high = sweep.wilson(95, 100)
    assert low == pytest.approx(0.888, abs=1e-3) and high == pytest.approx(0.978, abs=1e-3)
    assert sweep.wilson(0, 10)[0] == 0.0 and sweep.wilson(10, 10)[1] == pytest.approx(1.0)


def test_bad_sweeps_are_one_line_errors():
    with pytest.raises(CableMJError, match="unknown sweep method 'sac'"):
        sweep.specs(["sac"], [3], ["reach"], 2)
    with pytest.raises(CableMJError, match="unknown task"):
        sweep.specs(["ppo"], [3], ["swim"], 2)


def test_a_tiny_sweep_runs_on_the_embedded_cluster_and_resumes(tmp_path, capsys):
    from cable_mj import cli

    argv = ["sweep", "--methods", "ppo", "qlearn", "gfs", "--robots", "3", "--seeds", "2", "--budget", "tiny",
            "--num-cpus", "2", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    runs = sweep.specs(["ppo", "qlearn", "gfs"], [3], ["reach"], 2)
    for spec in runs:
        folder = spec.folder(tmp_path)
        assert {p.name for p in folder.iterdir()} >= {"controller.json", "metrics.json", "curve.json", "config.json"}
        config = json.loads((folder / "config.json").read_text())
        assert config["budget"] == "tiny" and config["commit"] and config["spec"]["seed"] == spec.seed
        assert json.loads((folder / "metrics.json").read_text())["test"]["n"] == sweep.TINY_TEST
    rows = json.loads((tmp_path / "sweep.json").read_text())["rows"]
    assert [(r["method"], r["seeds"], r["n"]) for r in rows] == [("gfs", 2, 8), ("ppo", 2, 8), ("qlearn", 2, 8)]
    assert all(0 <= r["wilson_low"] <= r["success_rate"] <= r["wilson_high"] <= 1 for r in rows)
    assert (tmp_path / "fig_curves.png").stat().st_size > 0
    # a restart: the done runs are skipped (no Ray needed), one lost run is redone
    lost = runs[0].folder(tmp_path) / "metrics.json"
    lost.unlink()
    stamp = runs[1].folder(tmp_path) / "metrics.json"
    before = stamp.stat().st_mtime_ns
    assert cli.main(argv) == 0
    assert lost.exists() and stamp.stat().st_mtime_ns == before
    assert cli.main(["sweep-report", str(tmp_path), "--out", str(tmp_path / "study" / "sweep")]) == 0
    assert "| ppo | 3 | reach | 2 |" in capsys.readouterr().out
    # the report names the command that makes its runs, and a study directory that holds it shows it
    report = json.loads((tmp_path / "study" / "sweep" / "sweep.json").read_text())
    assert report["command"] == "cable-mj sweep --methods gfs ppo qlearn --robots 3 --tasks reach --seeds 2 --budget tiny"
    from cable_mj.study import _sweep_report, sweep_section, StudyConfig

    shown = _sweep_report(tmp_path / "study")
    assert "| qlearn | 3 | reach | 2 |" in "\n".join(sweep_section(StudyConfig(), {"sweep": shown}))
    assert _sweep_report(tmp_path / "nowhere") is None
