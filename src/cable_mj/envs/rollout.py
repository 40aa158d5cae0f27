"""The closed-loop evaluator: a team policy on a batch of episodes, scored (docs/protocol.md).

:func:`run_episodes` is a short loop over :class:`cable_mj.envs.batch.BatchEnv` (which holds the
physics backends, the scoring rule and the recorder; see its docstring for what each metric
means); :func:`summarize` and :func:`episode_rows` turn the result into the report figures.
"""

from __future__ import annotations

import sys

import numpy as np
from tqdm import tqdm

from cable_mj.envs.batch import BatchEnv, Episodes
from cable_mj.envs.compiled import kernel_of, run_periods
from cable_mj.envs.policy import check_policy
from cable_mj.errors import CableMJError
from cable_mj.physics.backends import BACKENDS
from cable_mj.physics.params import CableParams


def dead_mask(n_robots: int, robots, batch: int) -> np.ndarray:
    """(B, N) ``dead`` mask with the motors of robot indices ``robots`` dead in every episode."""
    mask = np.zeros((batch, n_robots), dtype=bool)
    for i in robots:
        if not isinstance(i, (int, np.integer)) or isinstance(i, bool) or not 0 <= i < n_robots:
            raise CableMJError(f"disabled robot {i}: robot index must be in 0..{n_robots - 1}")
        mask[:, i] = True
    return mask


def _check_shape(targets) -> np.ndarray:
    try:
        targets = np.asarray(targets, dtype=float)
    except (TypeError, ValueError):
        raise CableMJError("targets must be a (B, 2) array of [x, y] numbers") from None
    if targets.ndim != 2 or targets.shape[1] != 2 or len(targets) == 0:
        raise CableMJError(f"targets must be a non-empty (B, 2) array of [x, y], got shape {targets.shape}")
    return targets


def run_episodes(
    params: CableParams,
    policy,
    targets,
    *,
    backend: str = "twin",
    layouts=None,
    dead=None,
    physics=None,
    delay=None,
    noise=None,
    seed=None,
    record: bool = False,
    progress: bool = False,
    threads: int | None = None,
    paths=None,
    track_from_s: float = 0.0,
    faults=None,
    compiled: bool = False,
) -> Episodes:
    """Run one closed-loop episode per target row from home and score it.

    ``layouts`` (B, N, 2) or ``physics`` (a CableParams per episode) give per-episode systems,
    ``dead`` (B, N) motors held at 0 V, ``delay`` (B,) control delays in periods, ``noise`` the
    sensor noise (one number or (B,), seeded by ``seed``), ``threads`` the worker threads
    (default: NUMBA_NUM_THREADS, every core unless set). A moving target: ``paths`` (B, K + 1, 2)
    with ``targets`` None, the tracking metrics counted from ``track_from_s``. ``faults``: mid-episode perturbations
    (:class:`cable_mj.envs.perturbations.Faults`, one row per episode). ``compiled``: run the
    periods and the policy in one compiled loop where both allow it (:mod:`cable_mj.envs.compiled`;
    the same episodes, to the bit for the hand rule and the GFS, to the networks' precision for
    PPO's and Q-learning's; numba builds it once per process, so it pays for long runs only).

    ``policy`` maps the robots' inputs (B, N, 4; its ``observations`` set's width) to voltages (B, N); a policy marked
    ``centralised = True`` (the oracle, :mod:`cable_mj.methods.oracle.planner`, the one exception to
    decentralisation) is called with the environment itself instead. A policy with ``brief`` is
    handed what every robot knows before it moves (:meth:`BatchEnv.briefing`)."""
    if backend not in BACKENDS:
        raise CableMJError(f"unknown backend {backend!r}; expected one of {tuple(BACKENDS)}")
    check_policy(policy)
    if paths is not None and targets is not None:
        raise CableMJError("give targets or target paths, not both")
    goal = {"paths": paths} if paths is not None else {"targets": _check_shape(targets)}
    count = len(next(iter(goal.values())))
    env = BatchEnv(
        params,
        count,
        backend=backend,
        frame=policy.frame,
        threads=threads,
        record=record,
        track_from_s=track_from_s,
        observations=getattr(policy, "observations", "paper"),
    )
    centralised = getattr(policy, "centralised", False)
    try:
        inputs = env.reset(
            **goal, layouts=layouts, physics=physics, dead=dead, delay=delay, noise=noise, seed=seed, faults=faults
        )
        if hasattr(policy, "brief"):
            policy.brief(env.briefing())
        kernel = kernel_of(env, policy) if compiled else None
        if kernel is not None:
            run_periods(env, kernel, inputs, params.n_control_steps)
            return env.episodes()
        for _ in tqdm(
            range(params.n_control_steps),
            disable=not progress,
            file=sys.stderr,
            unit="step",
            desc=f"{backend} x{count}",
        ):
            inputs, *_ = env.step(policy(env) if centralised else policy(inputs))
            if not env.running.any():
                break
        return env.episodes()
    finally:
        env.close()


# -- reporting ---------------------------------------------------------------------------------


def _stat(values: np.ndarray, fn) -> float | None:
    """``fn`` over the finite values, None when there are none (JSON has no NaN)."""
    values = values[np.isfinite(values)]
    return float(fn(values)) if len(values) else None


def summarize(episodes: Episodes) -> dict:
    """The per-method figures of docs/protocol.md: counts out of n, arrival times, Eqn 2 cost, steady-state
    error; and the effort: energy, mean |dV| per control period, steady-state ripple."""
    return {
        "n": int(len(episodes.cost)),
        "successes": int(episodes.success.sum()),
        "arrivals": int(episodes.arrived.sum()),
        "broken": int(episodes.broken.sum()),
        "mean_arrival_s": _stat(episodes.arrival_time, np.mean),
        "max_arrival_s": _stat(episodes.arrival_time, np.max),
        "mean_settling_s": _stat(episodes.settling_time, np.mean),
        "mean_cost": _stat(episodes.cost, np.mean),
        "mean_sse_m": _stat(episodes.sse, np.mean),
        "max_sse_m": _stat(episodes.sse, np.max),
        "mean_energy_j": _stat(episodes.energy_j, np.mean),
        "mean_abs_dv_v": _stat(episodes.mean_abs_dv, np.mean),
        "mean_ripple_v": _stat(episodes.ripple_v, np.mean),
    }


def summarize_recovery(episodes: Episodes) -> dict:
    """After a mid-episode perturbation: episodes struck, those back within the arrival radius
    for good, and their recovery times (s; None when nothing struck)."""
    recovery = _recovery(episodes)
    struck = ~np.isnan(recovery)
    if not struck.any():
        return {"faulted": 0, "recovered": None, "mean_recovery_s": None, "max_recovery_s": None}
    return {
        "faulted": int(struck.sum()),
        "recovered": int(np.isfinite(recovery).sum()),
        "mean_recovery_s": _stat(recovery, np.mean),
        "max_recovery_s": _stat(recovery, np.max),
    }


def _recovery(episodes: Episodes) -> np.ndarray:
    """The episodes' recovery times, NaN for every one where they were not recorded."""
    return np.full(len(episodes.success), np.nan) if episodes.recovery_s is None else episodes.recovery_s


def episode_rows(episodes: Episodes, targets: np.ndarray) -> list[dict]:
    """One JSON-ready dict per episode (NaN -> None)."""

    def num(x) -> float | None:
        return float(x) if np.isfinite(x) else None

    recovery = _recovery(episodes)
    return [
        {
            "target": [float(t[0]), float(t[1])],
            "success": bool(episodes.success[b]),
            "arrived": bool(episodes.arrived[b]),
            "arrival_s": num(episodes.arrival_time[b]),
            "cost": num(episodes.cost[b]),
            "sse_m": num(episodes.sse[b]),
            "broken": bool(episodes.broken[b]),
            "t_end": num(episodes.t_end[b]),
            "settling_s": num(episodes.settling_time[b]),
            "energy_j": num(episodes.energy_j[b]),
            "mean_abs_dv_v": num(episodes.mean_abs_dv[b]),
            "ripple_v": num(episodes.ripple_v[b]),
            "recovery_s": num(recovery[b]),
        }
        for b, t in enumerate(np.asarray(targets))
    ]
