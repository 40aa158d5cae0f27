"""Every shipped controller scores exactly what it scored when ``tests/data/shipped_scores.json``
was written: the summaries and a hash of every per-episode metric, bit for bit, on the 100 test
targets. A change to the physics, the scoring or a controller loader that moves any result fails
here. After a deliberate change, regenerate with ``python tests/test_shipped_scores.py --write``
and say why in the commit."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cable_mj.methods import load_policy
from cable_mj.params import CableParams
from cable_mj.rollout import run_episodes, summarize
from cable_mj.scenarios import scenario_set

DATA = Path(__file__).parent / "data" / "shipped_scores.json"
CASES = [("baseline", 3), ("baseline", 5), ("gfs", 3), ("gfs", 5), ("gfs-shared", 3), ("gfs-shared", 5),
         ("qlearn", 3), ("qlearn", 5), ("qlearn-table", 3), ("qlearn-table", 5)]
#: MuJoCo is ~30x slower: the fast policies only (the twin covers all, and equals MuJoCo).
MUJOCO_CASES = [("baseline", 5), ("qlearn", 3)]
#: The summary fields the reference holds (it predates the effort metrics).
FIELDS = ("n", "successes", "arrivals", "broken", "mean_arrival_s", "max_arrival_s", "mean_settling_s", "mean_cost",
          "mean_sse_m", "max_sse_m")


def digest(episodes) -> str:
    h = hashlib.sha256()
    for field in ("cost", "t_end", "arrival_time", "settling_time", "sse", "success", "broken", "arrived"):
        h.update(np.ascontiguousarray(getattr(episodes, field)).tobytes())
    return h.hexdigest()


def score(method: str, n: int, backend: str) -> dict:
    params = CableParams(n_robots=n)
    episodes = run_episodes(params, load_policy(method, params), scenario_set(params, "test"), backend=backend)
    summary = summarize(episodes)
    return {"summary": {k: summary[k] for k in FIELDS}, "sha256": digest(episodes)}


@pytest.mark.parametrize("method, n, backend", [(m, n, "twin") for m, n in CASES] +
                         [(m, n, "mujoco") for m, n in MUJOCO_CASES])
def test_shipped_controller_scores_unchanged(method, n, backend):
    expected = json.loads(DATA.read_text())[f"{method}/{n}/{backend}"]
    assert score(method, n, backend) == expected


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    table = {f"{m}/{n}/{b}": score(m, n, b) for b in ("twin", "mujoco") for m, n in CASES}
    DATA.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
