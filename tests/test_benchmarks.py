"""The benchmark scripts still run (at toy sizes). They measure speed; this only checks they work."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*argv: str) -> list[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run(
        [sys.executable, "-W", "ignore", *argv], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip().splitlines()


@pytest.mark.parametrize(
    "script, args, last",
    [
        ("benchmarks/bench_rollout.py", ["--quick"], "compiled_closed_loop_vs_vector_env: baseline "),
        (
            "benchmarks/bench_fuzzy.py",
            ["--batch", "2000", "--skfuzzy", "3", "--closed-loop-episodes", "8"],
            "ratio (shared / skfuzzy)",
        ),
    ],
)
def test_benchmark_runs(script, args, last):
    lines = _run(script, *args)
    assert lines[-1].startswith(last) and lines[-1].rstrip().endswith("x")


def test_the_scale_benchmark_runs_many_teams_and_fits_the_growth():
    lines = _run("benchmarks/bench_scale.py", "--quick")
    assert lines[-1].startswith("policy_growth: ") and lines[-1].rstrip().endswith("x")
    many = next(line for line in lines if line.startswith("8 teams of N = 100 x 0.5 s"))
    successes, teams = (int(v) for v in many.split("; ")[1].split()[0].split("/"))
    assert teams == 8 and 0 <= successes <= 8 and "4,000 env-steps in" in many and "process peak" in many
    spread = next(line for line in lines if line.startswith("2 teams of N = 300 x 0.5 s"))  # a spread team
    assert "1,000 env-steps in" in spread and "/2 strict successes" in spread


def test_the_rollout_profile_splits_each_period():
    """``--profile``: one line per controller whose parts add up to its period."""
    lines = _run("benchmarks/bench_rollout.py", "--profile", "--quick")
    assert [line.split()[0] for line in lines[1:]] == ["baseline", "gfs"]
    for line in lines[1:]:
        total = float(line.split()[1])
        parts = [
            float(word) for word in line.split(": ")[1].replace(",", "").split() if word.replace(".", "").isdigit()
        ]
        assert len(parts) == 4 and sum(parts) == pytest.approx(total, abs=0.02)  # printed to 0.01 ms
        assert parts[2] > 0  # the policy's call is found, whichever module defines the team's class


@pytest.mark.slow
def test_the_training_benchmark_runs():
    lines = _run(
        "benchmarks/bench_training.py",
        "--ga-generations",
        "1",
        "2",
        "--qlearn-episodes",
        "10",
        "--ppo-env-steps",
        "8192",
        "--ppo-update-epochs",
        "1",
    )
    assert lines[-3].startswith("ga_100_generations: ") and lines[-1].startswith("ppo_to_50_of_50: ")
    assert any(line.startswith("ppo ") and " 1 epoch(s) per update: " in line for line in lines)  # it reached the run


@pytest.mark.slow
def test_the_training_benchmark_profiles_ppo():
    lines = _run("benchmarks/bench_training.py", "--profile", "--ppo-env-steps", "8192")
    assert lines[0].startswith("ppo 0.01 M env-steps under cProfile: ")
    total = float(lines[0].split(": ")[1].split()[0])
    learner = [float(part.split()[-3]) for part in lines[1].split(": ", 1)[1].split(", ")]
    assert lines[1].startswith("learner: update ") and sum(learner) == pytest.approx(total, abs=0.3)  # printed to 0.1 s
    assert learner[0] > 0 and lines[2].startswith("torch kernels: tanh ") and lines[3].endswith("x)")
