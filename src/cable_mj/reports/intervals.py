"""Seeds as the statistical unit (Agarwal et al., NeurIPS 2021), through the ``rliable`` library.

A training run is one sample: its score on a task is its success rate over that task's test
episodes. Per (method, N, task) the report gives the interquartile mean of the per-seed rates
with a stratified-bootstrap 95 % interval over seeds; between two methods on the same (N, task)
the probability that a run of one scores higher than a run of the other, with its interval; per
(method, N) across tasks, the performance profile (the share of runs whose rate exceeds tau).
Pooling episodes over seeds into one binomial interval (the Wilson column the report keeps
beside these) counts seeds x episodes trials and is narrower than the spread between seeds.

rliable's bootstrap draws its resamples from numpy's global generator whatever ``random_state``
it is given, so :func:`seeded` sets that generator from :data:`BOOTSTRAP_SEED` for each call and
puts it back after: the same runs give the same intervals.
"""

from __future__ import annotations

import contextlib

import numpy as np

from cable_mj.errors import CableMJError

BOOTSTRAP_SEED = 0
#: Bootstrap replications: 2000 puts the interval ends within ~0.5 % of a 50 000-rep run.
REPS = 2000
#: The thresholds of the performance profiles (success rate).
TAUS = np.linspace(0.0, 1.0, 21)


def _rliable():
    try:
        from rliable import library, metrics
    except ModuleNotFoundError:
        raise CableMJError("the statistics over seeds need rliable: pip install 'cable_mj[sweep]'") from None
    return library, metrics


@contextlib.contextmanager
def seeded(seed: int = BOOTSTRAP_SEED):
    """numpy's global generator seeded for the block, then restored (see the module docstring)."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def iqm(rates) -> dict:
    """IQM of per-seed scores (success rates, arrival ratios) with its stratified-bootstrap 95 % interval."""
    library, metrics = _rliable()
    scores = np.asarray(rates, dtype=float).reshape(-1, 1)
    with seeded():
        point, interval = library.get_interval_estimates(
            {"x": scores}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=REPS
        )
    return {"iqm": float(point["x"][0]), "low": float(interval["x"][0, 0]), "high": float(interval["x"][1, 0])}


def improvement(rates_x, rates_y) -> dict:
    """P(a run of X beats a run of Y), ties counted half, with its bootstrap 95 % interval."""
    library, metrics = _rliable()
    x = np.asarray(rates_x, dtype=float).reshape(-1, 1)
    y = np.asarray(rates_y, dtype=float).reshape(-1, 1)
    with seeded():
        point, interval = library.get_interval_estimates(
            {"xy": [x, y]}, lambda a, b: np.array([metrics.probability_of_improvement(a, b)]), reps=REPS
        )
    return {
        "probability": float(point["xy"][0]),
        "low": float(interval["xy"][0, 0]),
        "high": float(interval["xy"][1, 0]),
    }


def profile(rates_by_task: dict[str, list[float]]) -> dict:
    """The performance profile over tasks of one (method, N): the fraction of (run, task)
    scores above each tau, with its 95 % band. Tasks with fewer seeds are cut to the fewest."""
    library, _ = _rliable()
    seeds = min(len(r) for r in rates_by_task.values())
    scores = np.array([list(r)[:seeds] for r in rates_by_task.values()], dtype=float).T  # (runs, tasks)
    with seeded():
        points, bands = library.create_performance_profile({"x": scores}, TAUS, reps=REPS)
    return {
        "tasks": list(rates_by_task),
        "seeds": seeds,
        "tau": TAUS.tolist(),
        "fraction": points["x"].tolist(),
        "low": bands["x"][0].tolist(),
        "high": bands["x"][1].tolist(),
    }
