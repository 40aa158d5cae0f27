"""Kill tests: a run SIGKILLed in the middle of writing leaves every earlier output intact,
and the next run cleans up after it and completes.

The child process is the real CLI; a wrapper stops it at the worst moment (mid checkpoint write:
data written, not yet renamed; mid study publish: new directory built, not yet swapped in) so
the kill lands there every time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cable_mj import cli
from cable_mj.io.outputs import TEMP_INFIX
from cable_mj.methods.qlearn import learner as qlearning
from cable_mj.physics.params import CableParams
from cable_mj.reports.study import StudyConfig, run_study

#: Runs the CLI (argv[2:]) and stops for good, after touching argv[1], at the Nth fsync of a file
#: whose name contains argv[1]'s marker text; os.fsync is what every atomic write calls last.
STOP_AT_FSYNC = """
import os, sys, time
from cable_mj import cli
marker, nth, pattern = sys.argv[1], int(sys.argv[2]), sys.argv[3]
real, seen = os.fsync, []
def fsync(fd):
    if pattern in os.readlink(f"/proc/self/fd/{fd}"):
        seen.append(fd)
        if len(seen) == nth:
            open(marker, "w").close()
            time.sleep(600)
    return real(fd)
os.fsync = fsync
sys.exit(cli.main(sys.argv[4:]))
"""

#: Runs a tiny study into argv[2] and stops for good, after touching argv[1], right before the
#: finished directory is swapped in.
STOP_BEFORE_SWAP = """
import sys, time
from cable_mj.io import outputs
from cable_mj.reports.study import StudyConfig, run_study
def swap(self, stage):
    open(sys.argv[1], "w").close()
    time.sleep(600)
outputs.OutputDir._swap = swap
run_study(sys.argv[2], StudyConfig(**{k: tuple(v) if isinstance(v, list) else v
                                      for k, v in __import__("json").loads(sys.argv[3]).items()}), figures=False)
"""


def kill_when(marker: Path, argv: list[str], timeout: float = 120) -> None:
    """Start ``argv``, wait for ``marker``, SIGKILL it."""
    child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    start = time.monotonic()
    while not marker.exists():
        if child.poll() is not None:
            raise AssertionError(f"child ended before the kill point: {child.stderr.read().decode()[-2000:]}")
        assert time.monotonic() - start < timeout, "child never reached the kill point"
        time.sleep(0.05)
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    child.stderr.close()


def temp_siblings(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if TEMP_INFIX in p.name)


QLEARN = [
    "train",
    "qlearn",
    "--robots",
    "3",
    "--scenarios",
    "2",
    "--episodes",
    "8",
    "--batch",
    "2",
    "--checkpoint-every",
    "1",
    "--min-visits",
    "1",
    "--max-epochs",
    "30",
    "--set",
    "episode_s=0.2",
    "--set",
    "hold_s=0.2",
]


def test_sigkill_during_a_checkpoint_write_keeps_the_last_checkpoint_and_resume_completes(tmp_path):
    out = tmp_path / "q.json"
    kill_when(
        tmp_path / "marker",
        [
            sys.executable,
            "-c",
            STOP_AT_FSYNC,
            str(tmp_path / "marker"),
            "3",
            f"q.ckpt.npz{TEMP_INFIX}",
            *QLEARN,
            "--out",
            str(out),
        ],
    )
    params = CableParams(n_robots=3).with_episode(0.2)
    cfg = qlearning.QConfig(scenarios=2, episodes=8, batch=2, checkpoint_every=1, min_visits=1, max_epochs=30)
    assert qlearning.load_checkpoint(tmp_path / "q.ckpt.npz", cfg, params).episode == 4  # the 2nd of 4
    assert len(temp_siblings(tmp_path)) == 1 and not out.exists()  # the killed write's half file
    assert cli.main([*QLEARN, "--out", str(out), "--resume"]) == 0
    assert temp_siblings(tmp_path) == [] and not list(tmp_path.glob("*.lock"))
    assert cli.main([*QLEARN, "--out", str(tmp_path / "whole.json")]) == 0  # never interrupted
    resumed, whole = (json.loads(p.read_text())["controller"] for p in (out, tmp_path / "whole.json"))
    assert resumed == whole


TINY_STUDY = {
    "teams": [3],
    "methods": ["gfs"],
    "n_test": 2,
    "backend": "twin",
    "shared": False,
    "fault_teams": [],
    "noise_levels": [0.0],
    "model_errors": [["stiffness", 1.2]],
    "video_teams": [],
    # every part runs, each as small as it goes: what is tested is the kill, not the numbers
    "ladder_methods": ["baseline", "gfs"],
    "ladder_levels": ["reach-heavy"],
    "track_methods": ["baseline"],
    "mujoco_methods": ["gfs"],
    "scorecard_teams": [3],
    "scorecard_methods": ["baseline", "gfs"],
    "mixed_methods": ["baseline", "gfs"],
    "physics_map_methods": ["baseline"],
    "physics_map_points": 2,
    "physics_map_targets": 2,
}


@pytest.mark.slow
@pytest.mark.long
def test_sigkill_during_a_study_leaves_the_previous_study_and_a_rerun_completes(tmp_path):
    out = tmp_path / "renders"
    config = StudyConfig(
        **{
            k: tuple(map(tuple, v)) if k == "model_errors" else tuple(v) if isinstance(v, list) else v
            for k, v in TINY_STUDY.items()
        }
    )
    run_study(out, config, figures=False)
    (out / "notes.txt").write_text("not the study's")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    kill_when(
        tmp_path / "marker",
        [sys.executable, "-c", STOP_BEFORE_SWAP, str(tmp_path / "marker"), str(out), json.dumps(TINY_STUDY)],
    )
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the old study, untouched
    assert len(temp_siblings(tmp_path)) == 1  # the killed run's finished but unpublished directory
    run_study(out, config, figures=False)
    assert temp_siblings(tmp_path) == [] and not list(tmp_path.glob("*.lock"))
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(after) == set(before) and after["study.md"] == before["study.md"]  # same seed, same study
    assert after["notes.txt"] == b"not the study's"
    assert json.loads(after["study.json"])["files"] == sorted(set(before) - {"notes.txt"})
