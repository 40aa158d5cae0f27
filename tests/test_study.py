"""The study is one command, and the same seed gives the same study.md."""

import json

import numpy as np
import pytest

from cable_mj import cli
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import irregular_layouts, scenario_set
from cable_mj.physics.params import CableParams


@pytest.mark.slow
@pytest.mark.long
def test_quick_study_is_reproducible(tmp_path, capsys):
    """The same study twice, once in one process and once in two workers taking its jobs."""
    for run, workers in (("a", "1"), ("b", "2")):
        assert cli.main(["study", "--quick", "--no-figures", "--workers", workers, "--out", str(tmp_path / run)]) == 0
    first, second = ((tmp_path / run / "study.md").read_text() for run in ("a", "b"))
    assert first == second
    results = [json.loads((tmp_path / run / "study.json").read_text())["results"] for run in ("a", "b")]
    assert results[0] == results[1]
    assert cli.main(["study", "--quick", "--workers", "3", "--out", str(tmp_path / "c")]) == 2  # 1 or 2 processes
    for section in (
        "The paper's comparison",
        "The twin against MuJoCo",
        "The difficulty ladder",
        "What the training runs learned",
        "One shared controller",
        "A robot fails",
        "Sensor noise",
        "Model error",
        "Faults while it runs",
    ):
        assert section in first
    for row in ("baseline (hand-written)", "knowledge seed (GA generation 0)", "oracle (centralised)"):
        assert f"| {row} | 3 |" in first  # the comparison's rows beyond the paper's two methods
    for row in results[0]["mujoco"]:  # the paper's method in both backends, on the same episodes
        assert row["twin"]["successes"] == row["mujoco"]["successes"]
        assert row["twin"]["mean_arrival_s"] == pytest.approx(row["mujoco"]["mean_arrival_s"], abs=0.02)
    assert "wrote" in capsys.readouterr().out


def test_irregular_layouts_surround_the_object():
    layouts = irregular_layouts(3, 50, seed=0)  # three robots often leave a half-plane open: redrawn
    assert layouts.shape == (50, 3, 2)
    for robots in layouts:
        CableParams(robot_positions=tuple(map(tuple, robots)))  # raises unless the layout surrounds the start
    np.testing.assert_array_equal(layouts, irregular_layouts(3, 50, seed=0))


def test_sensor_noise_hurts_and_is_seeded():
    params = CableParams(n_robots=3)
    targets = scenario_set(params, "test", 4)
    policy = baseline_policy(params)
    clean = run_episodes(params, policy, targets)
    noisy = [run_episodes(params, policy, targets, noise=0.2, seed=1) for _ in range(2)]
    np.testing.assert_array_equal(noisy[0].cost, noisy[1].cost)
    assert noisy[0].cost.mean() > clean.cost.mean()


def test_the_jobs_go_to_whichever_worker_is_free_and_a_dead_worker_is_one_line():
    import threading
    import time
    from concurrent.futures import ThreadPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    from cable_mj.errors import CableMJError
    from cable_mj.reports.study import _run_jobs

    where = {}

    def job(name):
        where[name] = threading.current_thread().name
        time.sleep(0.5 if name == "long" else 0.01)
        return name.upper()

    pools = [ThreadPoolExecutor(1, thread_name_prefix=p) for p in ("a", "b")]
    ended = []
    names = ["long", "s1", "s2", "s3"]
    assert _run_jobs(names, pools, lambda name: (job, name), ended.append) == {n: n.upper() for n in names}
    assert sorted(ended) == sorted(names)
    assert {where[n][0] for n in ("s1", "s2", "s3")} == {"b"}  # the short ones beside the long one

    class Dead:
        def submit(self, *args):
            raise BrokenProcessPool("gone")

    with pytest.raises(CableMJError, match="a study worker process died"):
        _run_jobs(names, [Dead()], lambda name: (job, name), ended.append)
    assert _run_jobs(["x"], [Dead(), pools[0]], lambda name: (job, name), ended.append) == {"x": "X"}
