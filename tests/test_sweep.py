"""A tiny sweep on the embedded Ray cluster: every run's files, the report, and a restart that
skips what is done."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cable_mj.errors import CableMJError
from cable_mj.reports import intervals, sweep, sweep_report
from cable_mj.reports.sweep_files import RunSpec

ROOT = Path(__file__).resolve().parents[1]

ray = pytest.importorskip("ray")


def test_wilson_interval():
    low, high = sweep_report.wilson(95, 100)
    assert low == pytest.approx(0.888, abs=1e-3) and high == pytest.approx(0.978, abs=1e-3)
    assert sweep_report.wilson(0, 10)[0] == 0.0 and sweep_report.wilson(10, 10)[1] == pytest.approx(1.0)


def test_seeds_are_the_unit_of_the_intervals():
    """The laptop sweep's Q-learning N = 3 seeds (100 93 100 50 66 of 100): the interval over
    seeds is far wider than the pooled Wilson one, holds the IQM, and repeats exactly."""
    pytest.importorskip("rliable")
    rates = [1.0, 0.93, 1.0, 0.5, 0.66]
    est = intervals.iqm(rates)
    assert est == intervals.iqm(rates)  # seeded bootstrap
    assert est["iqm"] == pytest.approx(np.mean([0.66, 0.93, 1.0]))  # the middle of 5 after trimming one each end
    assert est["low"] <= est["iqm"] <= est["high"]
    low, high = sweep_report.wilson(409, 500)
    assert est["high"] - est["low"] > 3 * (high - low)
    better = intervals.improvement([1.0] * 5, [0.5] * 5)
    assert better["probability"] == 1.0 and intervals.improvement([0.5] * 5, [1.0] * 5)["probability"] == 0.0
    assert intervals.improvement(rates, rates)["probability"] == 0.5


def test_bad_sweeps_are_one_line_errors():
    with pytest.raises(CableMJError, match="unknown sweep method 'sac'"):
        sweep.specs(["sac"], [3], ["reach"], 2)
    with pytest.raises(CableMJError, match="unknown task"):
        sweep.specs(["ppo"], [3], ["swim"], 2)


@pytest.mark.slow
@pytest.mark.long
def test_a_tiny_sweep_runs_on_the_embedded_cluster_and_resumes(tmp_path, capsys):
    from cable_mj import cli

    argv = [
        "sweep",
        "--methods",
        "ppo",
        "qlearn",
        "gfs",
        "--robots",
        "3",
        "--seeds",
        "2",
        "--budget",
        "tiny",
        "--num-cpus",
        "2",
        "--out",
        str(tmp_path),
    ]
    assert cli.main(argv) == 0
    runs = sweep.specs(["ppo", "qlearn", "gfs"], [3], ["reach"], 2)
    for spec in runs:
        folder = spec.folder(tmp_path)
        assert {p.name for p in folder.iterdir()} >= {"controller.json", "metrics.json", "curve.json", "config.json"}
        config = json.loads((folder / "config.json").read_text())
        assert config["budget"] == "tiny" and config["commit"] and config["spec"]["seed"] == spec.seed
        assert json.loads((folder / "metrics.json").read_text())["test"]["n"] == sweep.TINY_TEST
    report = json.loads((tmp_path / "sweep.json").read_text())
    rows = report["rows"]
    assert [(r["method"], r["seeds"], r["n"], r["seed_ids"]) for r in rows] == [
        ("gfs", 2, 8, [0, 1]),
        ("ppo", 2, 8, [0, 1]),
        ("qlearn", 2, 8, [0, 1]),
    ]
    assert all(0 <= r["wilson_low"] <= r["success_rate"] <= r["wilson_high"] <= 1 for r in rows)
    assert all(0 <= r["iqm"]["low"] <= r["iqm"]["iqm"] <= r["iqm"]["high"] <= 1 for r in rows)
    # the shipped N = 3 reach controllers are scored on the same 4 episodes and ranked among the seeds
    assert all(r["shipped"]["n"] == sweep.TINY_TEST and 1 <= r["shipped"]["rank"] <= 3 for r in rows)
    assert {(p["x"], p["y"]) for p in report["improvement"]} == {("gfs", "ppo"), ("gfs", "qlearn"), ("ppo", "qlearn")}
    assert (tmp_path / "fig_curves.png").stat().st_size > 0
    # the tidy tables: one row per test episode, per run and per curve point
    import csv

    episodes = list(csv.DictReader((tmp_path / "episodes.csv").open()))
    assert len(episodes) == 6 * sweep.TINY_TEST and set(episodes[0]) == set(sweep_report.EPISODE_FIELDS)
    seeds = list(csv.DictReader((tmp_path / "seeds.csv").open()))
    assert sorted((r["method"], r["seed"]) for r in seeds) == sorted(
        (m, str(k)) for m in ("gfs", "ppo", "qlearn") for k in (0, 1)
    )
    assert sum(int(r["successes"]) for r in seeds) == sum(e["success"] == "True" for e in episodes)
    assert len(list(csv.DictReader((tmp_path / "curves.csv").open()))) == sum(
        len(json.loads((s.folder(tmp_path) / "curve.json").read_text())) for s in runs
    )
    # a restart: the done runs are skipped (no Ray needed), one lost run is redone
    lost = runs[0].folder(tmp_path) / "metrics.json"
    lost.unlink()
    stamp = runs[1].folder(tmp_path) / "metrics.json"
    before = stamp.stat().st_mtime_ns
    assert cli.main(argv) == 0
    assert lost.exists() and stamp.stat().st_mtime_ns == before
    assert cli.main(["sweep-report", str(tmp_path), "--out", str(tmp_path / "study" / "sweep")]) == 0
    assert "| ppo | 3 | reach | 2 |" in capsys.readouterr().out
    assert cli.main(["sweep-report", str(tmp_path), "--out", str(tmp_path / "again"), "--no-shipped"]) == 0
    assert all(r["shipped"] is None for r in json.loads((tmp_path / "again" / "sweep.json").read_text())["rows"])
    # the report names the command that makes its runs, and a study directory that holds it shows it
    report = json.loads((tmp_path / "study" / "sweep" / "sweep.json").read_text())
    assert (
        report["command"] == "cable-mj sweep --methods gfs ppo qlearn --robots 3 --tasks reach --seeds 2 --budget tiny"
    )
    from cable_mj.reports.study import StudyConfig, _sweep_report, sweep_section

    shown = _sweep_report(tmp_path / "study")
    assert "| qlearn | 3 | reach | 2 |" in "\n".join(sweep_section(StudyConfig(), {"sweep": shown}))
    assert _sweep_report(tmp_path / "nowhere") is None


def test_the_shipped_budget_trains_the_shipped_files_recipe_with_the_sweeps_seed(tmp_path, capsys):
    from cable_mj import cli
    from cable_mj.methods import get

    spec = RunSpec("gfs-shared", 3, "reach-random", 4)
    settings = sweep.run_settings(spec, "shipped")
    meta = json.loads((ROOT / "controllers" / "gfs-shared-reach-random.json").read_text())["metadata"]
    shipped = meta.get("config") or meta
    assert settings["seed"] == 4 and settings["task"] == "reach-random"
    assert (settings["generations"], settings["more_robots"]) == (shipped["generations"], (5,))
    cfg = get("gfs-shared").training().config(settings, {})
    assert (cfg.robots, cfg.more_robots, cfg.shared, cfg.seed) == (3, (5,), True, 4)
    assert sweep.run_settings(RunSpec("gfs", 3, "reach", 0), "laptop")["generations"] == 20  # as before
    with pytest.raises(CableMJError, match="sweep its recipe with --robots 3"):
        sweep.run_settings(RunSpec("gfs-shared", 5, "reach-random", 0), "shipped")
    argv = ["sweep", "--methods", "ppo", "--robots", "3", "--tasks", "reach-random", "--seeds", "1"]
    assert cli.main([*argv, "--budget", "shipped", "--out", str(tmp_path / "s")]) == 2  # before Ray starts
    assert "no ppo controller ships trained on reach-random" in capsys.readouterr().err
