"""Moving targets: paths a target follows inside the workspace, at speeds the motors can follow.

A path is the target's position at every control time t_k = k * control_period, k = 0..K, the
array :meth:`cable_mj.envs.batch.BatchEnv.reset` takes as ``paths`` (K + 1, 2). Three shapes, each
about the object's start point and turned by a random angle: a ``circle``, a ``figure-eight``
(Gerono's lemniscate, x = A sin s, y = A/2 sin 2s) and ``waypoints`` (straight runs between
random workspace points, which stay inside because the workspace is convex). Each moves at a
given speed (the figure-eight's fastest, at its crossing).

How fast can the object follow? A cable's length changes at the object's speed along it, and
the spool feeding it moves at most ``v0 (1 -/+ T / F_stall)`` (12 V against, or with, the
cable tension T: in, or out), v0 the no-load speed. The object moving at speed v in direction
d needs |u_i . d| v of reel speed from cable i (u_i toward robot i), so its top speed is
min_i v_i / |u_i . d|, and the slowest direction is straight at a robot, where one spool reels
in at its full speed: :func:`speed_limit` = ``v0 (1 - T_home / F_stall)``, 0.084 m/s for the
default motor and cables at any regular team size (T_home = 47.8 N). Off centre the taut
cables pull harder and the limit falls, so tracking tasks stay below it.
"""

from __future__ import annotations

import numpy as np

from cable_mj.envs.target_sets import sample_targets
from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams

SHAPES = ("circle", "figure-eight", "waypoints")
#: Shapes use this fraction of the largest circle about the start point inside the workspace.
FILL = 0.7


def speed_limit(params: CableParams, directions: int = 720) -> float:
    """The object speed (m/s) the motors allow in every direction from the start point, at the
    home tension (see the module docstring)."""
    tension = params.stiffness * (params.initial_cable_length - params.rest_length)
    reel_in = params.noload_speed * (1.0 - tension / params.stall_force)
    reel_out = params.noload_speed * (1.0 + tension / params.stall_force)
    if reel_in <= 0:
        return 0.0
    toward = params.robots - params.home_object_position
    toward /= np.linalg.norm(toward, axis=1, keepdims=True)
    angle = np.linspace(0.0, 2 * np.pi, directions, endpoint=False)
    d = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    along = d @ toward.T  # (directions, N): > 0 shortens cable i (reel in)
    need = np.where(along > 0, along / reel_in, -along / reel_out)
    return float(1.0 / need.max(axis=1).max())


def inner_radius(params: CableParams) -> float:
    """Radius of the largest circle about the start point inside the workspace polygon."""
    a, b = params.workspace, np.roll(params.workspace, -1, axis=0)
    edge = b - a
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / np.linalg.norm(edge, axis=1, keepdims=True)
    return float(np.min(-np.einsum("kj,kj->k", params.home_object_position - a, normal)))


def _turn(points: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def path(params: CableParams, shape: str, speed: float, rng: np.random.Generator) -> np.ndarray:
    """One path (K + 1, 2) of ``shape`` at ``speed`` m/s, its phase, turn and points from ``rng``."""
    if shape not in SHAPES:
        raise CableMJError(f"unknown path shape {shape!r}; expected one of {SHAPES}")
    if not speed > 0:
        raise CableMJError(f"path speed must be > 0 m/s, got {speed}")
    t = np.arange(params.n_control_steps + 1) * params.control_period
    size = FILL * inner_radius(params)
    home = params.home_object_position
    if shape == "circle":
        sense = rng.choice([-1.0, 1.0])
        s = rng.uniform(0, 2 * np.pi) + sense * speed / size * t
        points = size * np.stack([np.cos(s), np.sin(s)], axis=1)
        return home + points
    if shape == "figure-eight":
        s = rng.uniform(0, 2 * np.pi) + speed / (size * np.sqrt(2.0)) * t  # |dp/ds| peaks at A sqrt 2
        points = size * np.stack([np.sin(s), 0.5 * np.sin(2 * s)], axis=1)
        return home + _turn(points, rng.uniform(0, 2 * np.pi))
    return _waypoints(params, speed, t, rng)


def _waypoints(params: CableParams, speed: float, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Straight runs at ``speed`` between random workspace points, as many as the episode needs."""
    reach = speed * t[-1]
    points = sample_targets(params, 2, int(rng.integers(2**31)))
    while np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)) < reach:
        points = np.vstack([points, sample_targets(params, 1, int(rng.integers(2**31)))])
    run = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    travelled = speed * t
    return np.stack([np.interp(travelled, run, points[:, k]) for k in range(2)], axis=1)
