"""Seeded target sets (docs/protocol.md): targets uniform in the robot polygon shrunk by 0.8.

Each split draws from its own fixed seed, mixed with the team size, so the training,
validation and test sets never depend on how many of another were asked for.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.io.outputs import OutputFile, show
from cable_mj.io.readers import read_json
from cable_mj.physics.params import CableParams, inside_polygon

SPLIT_SEEDS = {"train": 11, "validation": 23, "test": 37}
DEFAULT_SIZES = {"train": 20, "validation": 20, "test": 100}


def sample_targets(params: CableParams, count: int, seed: int) -> np.ndarray:
    """``count`` targets, uniform over the workspace polygon (rejection from its bounding box)."""
    if count < 0:
        raise CableMJError(f"target count must be >= 0, got {count}")
    rng = np.random.default_rng(seed)
    poly = params.workspace
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    out = np.empty((0, 2))
    while len(out) < count:
        cand = rng.uniform(lo, hi, size=(max(16, 2 * (count - len(out))), 2))
        out = np.concatenate([out, cand[inside_polygon(poly, cand)]])
    return out[:count]


def scenario_set(params: CableParams, split: str, count: int | None = None) -> np.ndarray:
    """The standard ``split`` targets ("train", "validation", "test") for this team size."""
    if split not in SPLIT_SEEDS:
        raise CableMJError(f"unknown scenario split {split!r}; expected one of {sorted(SPLIT_SEEDS)}")
    count = DEFAULT_SIZES[split] if count is None else count
    seed = int(np.random.SeedSequence([SPLIT_SEEDS[split], params.n_robots]).generate_state(1)[0])
    return sample_targets(params, count, seed)


def check_targets(params: CableParams, targets) -> np.ndarray:
    """Targets as a (K, 2) float array, or a one-line error naming the first bad one."""
    try:
        arr = np.array(targets, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise CableMJError("targets must be a list of [x, y] pairs of numbers") from None
    if arr.ndim == 1 and arr.shape == (2,):
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise CableMJError(f"targets must be a list of [x, y] pairs, got shape {arr.shape}")
    bad = ~np.all(np.isfinite(arr), axis=1)
    if bad.any():
        raise CableMJError(f"target {int(np.argmax(bad))} is not a finite point: {arr[np.argmax(bad)].tolist()}")
    outside = ~inside_polygon(params.workspace, arr, margin=-1e-9) if len(arr) else np.zeros(0, bool)
    if outside.any():
        k = int(np.argmax(outside))
        raise CableMJError(
            f"target {k} at ({arr[k, 0]:.3f}, {arr[k, 1]:.3f}) m is outside the {params.n_robots}-robot workspace "
            f"(the robot polygon shrunk by {params.workspace_scale})"
        )
    return arr


def save_targets(path: str | Path, targets: np.ndarray) -> None:
    """Write targets as a JSON list of [x, y], atomically."""
    OutputFile(path, "targets file").write_text(json.dumps(np.asarray(targets, dtype=float).tolist(), indent=1) + "\n")


def load_targets(path: str | Path, params: CableParams) -> np.ndarray:
    """Read a JSON list of [x, y] targets (or ``{"targets": [...]}``) and check they lie in the workspace."""
    data = read_json(path, "targets file")
    if isinstance(data, dict) and "targets" in data:
        data = data["targets"]
    if not isinstance(data, list) or not data:
        raise CableMJError(f"targets file {show(path)} must hold a non-empty list of [x, y] pairs")
    for k, t in enumerate(data):
        if not (
            isinstance(t, list)
            and len(t) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in t)
        ):
            raise CableMJError(
                f"targets file {show(path)}: target {k} must be [x, y] with two numbers, got {json.dumps(t)[:60]}"
            )
    try:
        return check_targets(params, data)
    except (TypeError, ValueError, OverflowError) as err:
        raise CableMJError(f"targets file {show(path)}: {' '.join(str(err).split())}") from None


def irregular_layouts(n_robots: int, count: int, seed: int) -> np.ndarray:
    """``count`` random layouts (count, N, 2): robots at random bearings, at least 180/N deg apart
    and with no gap of 180 deg or more (so they surround the object), 0.4-0.6 m from the origin."""
    rng = np.random.default_rng([seed, n_robots])
    layouts: list[np.ndarray] = []
    min_gap = math.pi / n_robots
    while len(layouts) < count:
        angles = np.sort(rng.uniform(0, 2 * math.pi, n_robots))
        gaps = np.diff(np.r_[angles, angles[0] + 2 * math.pi])
        if gaps.min() < min_gap:
            continue
        radii = rng.uniform(0.4, 0.6, n_robots)
        if gaps.max() >= math.pi:
            continue
        layouts.append(np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1))
    return np.array(layouts)


def irregular_scenarios(n_robots: int, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random layouts and one target in each layout's own workspace (target k drawn with seed + k)."""
    layouts = irregular_layouts(n_robots, count, seed)
    targets = np.array(
        [
            sample_targets(CableParams(robot_positions=tuple(map(tuple, r))), 1, seed=seed + k)[0]
            for k, r in enumerate(layouts)
        ]
    ).reshape(-1, 2)
    return layouts, targets
