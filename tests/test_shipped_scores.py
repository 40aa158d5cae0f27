"""Every shipped controller scores what it scored when ``tests/data/shipped_scores.json`` was
written, on the 100 test targets: the counts (successes, arrivals, broken cables) exactly, every
other summary figure within a tolerance of its own.

Why not bit for bit: a new numpy, numba, MuJoCo or CPU moves the last bit of a float, and a
controller that chatters amplifies it (a 1-ulp nudge of the targets moves the hand rule's mean
steady-state error at N = 3 by 20 %, its mean cost by 0.8 %, while the smooth rule at N = 5
moves by 1e-13). So each figure's tolerance is measured when the file is written: the figure is
recomputed with the targets nudged by 1 to 3 ulp (:data:`NUDGES`), and the tolerance is
:data:`MARGIN` times the largest move, never below a floor (:data:`FLOORS`: 1e-9 relative for
costs and errors, as for the physics against MuJoCo; 10 ms for times, half a control period).
A change to the physics, the scoring or a loader moves a figure far outside its band or changes
a count; a new release of a dependency does not.

After a deliberate change, regenerate with ``python tests/test_shipped_scores.py --write`` (a few
minutes) and say why in the commit; a new shipped controller's cases alone: ``--add``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cable_mj.envs.rollout import run_episodes, summarize
from cable_mj.envs.target_sets import scenario_set
from cable_mj.methods import load_policy
from cable_mj.physics.params import CableParams

DATA = Path(__file__).parent / "data" / "shipped_scores.json"
CASES = [
    ("baseline", 3),
    ("baseline", 5),
    ("gfs", 3),
    ("gfs", 5),
    ("gfs-shared", 3),
    ("gfs-shared", 5),
    ("qlearn", 3),
    ("qlearn", 5),
    ("qlearn-table", 3),
    ("qlearn-table", 5),
    ("ppo", 3),
    ("ppo", 5),
    ("ppo-shared", 3),
    ("ppo-shared", 5),
    ("ppo-memory", 3),
    ("ppo-memory", 5),
    ("student", 3),
    ("student", 5),
]
#: MuJoCo is ~30x slower: the fast policies only (the twin covers all, and equals MuJoCo).
MUJOCO_CASES = [("baseline", 5), ("qlearn", 3)]
#: Compared exactly.
COUNTS = ("n", "successes", "arrivals", "broken")
#: Compared within a tolerance: relative for costs and errors, absolute (s) for times.
RELATIVE = ("mean_cost", "mean_sse_m", "max_sse_m", "mean_energy_j", "mean_abs_dv_v", "mean_ripple_v")
ABSOLUTE = ("mean_arrival_s", "max_arrival_s", "mean_settling_s")
FLOORS = {"relative": 1e-9, "absolute": 0.01}
#: The calibration: targets scaled by (1 + k * eps), and the band around the largest move it causes.
NUDGES = (1, -1, 2, -2, 3, -3)
MARGIN = 4.0


def score(method: str, n: int, backend: str, nudge: int = 0) -> dict:
    params = CableParams(n_robots=n)
    targets = scenario_set(params, "test") * (1 + nudge * np.finfo(float).eps)
    episodes = run_episodes(params, load_policy(method, params), targets, backend=backend)
    summary = summarize(episodes)
    return {k: summary[k] for k in COUNTS + RELATIVE + ABSOLUTE}


def move(field: str, a, b) -> float:
    """How far figure ``field`` moved from ``a`` to ``b``, in the units of its tolerance."""
    if a is None or b is None:
        return 0.0 if a is None and b is None else np.inf
    return abs(b - a) / max(abs(a), 1e-300) if field in RELATIVE else abs(b - a)


def calibrate(method: str, n: int, backend: str) -> dict:
    """The reference figures and each one's tolerance (see the module docstring)."""
    reference = score(method, n, backend)
    moved = [score(method, n, backend, k) for k in NUDGES]
    tolerance = {
        f: max(
            FLOORS["relative" if f in RELATIVE else "absolute"],
            MARGIN * max(move(f, reference[f], m[f]) for m in moved),
        )
        for f in RELATIVE + ABSOLUTE
    }
    counts_moved = sorted({f for m in moved for f in COUNTS if m[f] != reference[f]})
    return {"summary": reference, "tolerance": tolerance, "counts_moved_by_nudges": counts_moved}


@pytest.mark.parametrize(
    "method, n, backend", [(m, n, "twin") for m, n in CASES] + [(m, n, "mujoco") for m, n in MUJOCO_CASES]
)
def test_shipped_controller_scores_unchanged(method, n, backend):
    expected = json.loads(DATA.read_text())["cases"][f"{method}/{n}/{backend}"]
    got = score(method, n, backend)
    assert {f: got[f] for f in COUNTS} == {f: expected["summary"][f] for f in COUNTS}
    outside = {
        f: (expected["summary"][f], got[f], expected["tolerance"][f])
        for f in RELATIVE + ABSOLUTE
        if not move(f, expected["summary"][f], got[f]) <= expected["tolerance"][f]
    }
    assert not outside, f"outside their tolerance (expected, got, tolerance): {outside}"


def test_calibration_would_catch_a_real_change():
    """The bands are narrow enough to matter: a 1 % stiffer cable (a real physics change) moves
    the smooth controller's cost far outside its band."""
    entry = json.loads(DATA.read_text())["cases"]["baseline/5/twin"]
    params = CableParams(n_robots=5, stiffness=CableParams().stiffness * 1.01)
    got = summarize(run_episodes(params, load_policy("baseline", params), scenario_set(params, "test")))
    assert move("mean_cost", entry["summary"]["mean_cost"], got["mean_cost"]) > 100 * entry["tolerance"]["mean_cost"]


if __name__ == "__main__" and sys.argv[1:] in (["--write"], ["--add"]):
    import mujoco
    import numba

    # --add: calibrate only the cases the file lacks (a new controller), keep the others as written
    kept = json.loads(DATA.read_text())["cases"] if sys.argv[1] == "--add" else {}
    cases = {
        key: kept[key] if key in kept else calibrate(m, n, b)
        for b, pairs in (("twin", CASES), ("mujoco", MUJOCO_CASES))
        for m, n in pairs
        for key in [f"{m}/{n}/{b}"]
    }
    DATA.write_text(
        json.dumps(
            {
                "about": "written by python tests/test_shipped_scores.py --write; tolerances measured as its docstring says",
                "versions": {"numpy": np.__version__, "numba": numba.__version__, "mujoco": mujoco.__version__},
                "nudges": list(NUDGES),
                "margin": MARGIN,
                "floors": FLOORS,
                "cases": cases,
            },
            indent=1,
            sort_keys=True,
        )
        + "\n"
    )
