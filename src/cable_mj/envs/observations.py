"""What each robot sees (docs/protocol.md), computed once for the suite, the evaluator and the RL interfaces.

Robot i gets four numbers about the object B and the target T, nothing about other robots:

1. ``rho_i = |r_i - r_B| - |r_i - r_T|``: how much farther the object is than the target
   (positive: reel in);
2. ``phi_i``: signed angle from robot->target to robot->object, in (-pi, pi];
3-4. the object's velocity, either in world axes (``frame="world"``, the paper) or in the
   robot's own frame (``frame="robot"``, Frontiers): radial = toward the object's start point,
   tangential = radial turned +90 deg. Robot-frame inputs are the same for every robot in the
   same relative situation, which is what lets one shared controller serve any team.

``scaled_inputs`` divides by the fixed ranges in :class:`CableParams` and clips to [-1, 1].

**Observation sets** (:data:`OBSERVATION_SETS`): ``paper`` is the four inputs above (every shipped
controller's); ``proprio`` adds what a spool robot reads of itself, never of another: 5. its
reel's length from home (by ``rho_scale``), 6. its reel's speed (by :data:`REEL_SPEED_SCALE`),
7. its motor current as a share of the stall current, (V - K v) / V_max (K the back-EMF
constant), each clipped to [-1, 1] and read through :data:`PROPRIO_NOISE`.
"""

from __future__ import annotations

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams


def _world_axes(vel: np.ndarray, robots: np.ndarray, center: np.ndarray):
    """The paper's velocity inputs: the object's velocity along world x and y."""
    return vel[..., 0], vel[..., 1]


def _robot_axes(vel: np.ndarray, robots: np.ndarray, center: np.ndarray):
    """Each robot's own axes: radial (toward ``center``) and tangential (radial turned +90 deg)."""
    inward = center[..., None, :] - robots
    inward = inward / np.linalg.norm(inward, axis=-1, keepdims=True)
    tangent = np.stack([-inward[..., 1], inward[..., 0]], axis=-1)
    return (
        np.einsum("bnk,bnk->bn", vel, np.broadcast_to(inward, vel.shape)),
        np.einsum("bnk,bnk->bn", vel, np.broadcast_to(tangent, vel.shape)),
    )


#: Observation set -> the inputs it hands each robot, in order (see the module docstring).
OBSERVATION_SETS = {
    "paper": ("rho", "phi", "v1", "v2"),
    "proprio": ("rho", "phi", "v1", "v2", "reel", "reel_speed", "current"),
}
#: A reel speed of this many m/s reads 1: the fastest motor of the ladder (reach-fast's 2.5 m/s).
REEL_SPEED_SCALE = 2.5
#: Standard deviation of the noise on each scaled proprioceptive input (reel, reel speed,
#: current). Why: a 12-bit magnetic encoder on the 12.5 mm spool resolves 0.01 mm, but cable
#: creep on the spool and gear backlash leave ~0.5 mm (0.001 of the 0.5 m scale); the speed,
#: differenced over the 20 ms period and filtered, ~2 mm/s (0.0008 of 2.5 m/s); a shunt current
#: sensor with a 10-bit ADC, ~1 % of the stall current.
PROPRIO_NOISE = (0.001, 0.0008, 0.01)
#: Seed of the proprioceptive noise when the caller gives none (its draws are always seeded).
PROPRIO_SEED = 0


def check_observations(name: str) -> str:
    """``name`` if it is an observation set, else a one-line error."""
    if not isinstance(name, str) or name not in OBSERVATION_SETS:  # a file's value may be any JSON
        raise CableMJError(f"unknown observation set {name!r}; expected one of {tuple(OBSERVATION_SETS)}")
    return name


def input_count(observations: str) -> int:
    """How many inputs each robot gets under an observation set."""
    return len(OBSERVATION_SETS[check_observations(observations)])


#: Input frame -> the two velocity components it gives each robot.
VELOCITY_AXES = {"world": _world_axes, "robot": _robot_axes}
FRAMES = tuple(VELOCITY_AXES)
#: Where each frame's inputs sit in an observation dict (the dm_control suite's keys).
OBSERVATION_KEYS = {"world": "inputs", "robot": "inputs_robot_frame"}


def check_frame(frame: str) -> str:
    """``frame`` if it is an input frame, else a one-line error."""
    if frame not in FRAMES:
        raise CableMJError(f"unknown input frame {frame!r}; expected one of {FRAMES}")
    return frame


def check_frames(frame, shape: tuple[int, int]) -> np.ndarray:
    """(B, N) bool, True where a robot's inputs are in its own frame: ``frame`` is one frame for
    all, one per robot (N,) or one per robot and episode (B, N) (a mixed team); else a one-line error."""
    if isinstance(frame, str):
        return np.full(shape, check_frame(frame) == "robot")
    frames = np.asarray(frame, dtype=object)
    if frames.shape not in (shape, shape[1:]):
        raise CableMJError(
            f"frames must be one frame, one per robot ({shape[1]}) or one per robot and episode "
            f"{shape}, got shape {frames.shape}"
        )
    for f in set(frames.reshape(-1)):
        check_frame(f)
    return np.broadcast_to(frames == "robot", shape).copy()


def raw_inputs(
    robots: np.ndarray,
    obj_pos: np.ndarray,
    obj_vel: np.ndarray,
    target: np.ndarray,
    frame: str = "world",
    center=(0.0, 0.0),
) -> np.ndarray:
    """Unscaled inputs, shape (B, N, 4): rho [m], phi [rad], two velocity components [m/s].

    ``robots`` is (N, 2) or (B, N, 2); ``obj_pos``, ``obj_vel``, ``target`` are (B, 2);
    ``center`` (2,) or (B, 2) is the point robot-frame axes face (default: the origin)."""
    from cable_mj.physics.kernels import atan2  # numba: only once something is observed

    check_frame(frame)
    obj_pos, obj_vel, target = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (obj_pos, obj_vel, target))
    robots = np.asarray(robots, dtype=float)  # (N, 2) broadcasts against (B, 1, 2) below
    to_obj = obj_pos[:, None, :] - robots
    to_tgt = target[:, None, :] - robots
    rho = np.linalg.norm(to_obj, axis=-1) - np.linalg.norm(to_tgt, axis=-1)
    cross = to_tgt[..., 0] * to_obj[..., 1] - to_tgt[..., 1] * to_obj[..., 0]
    dot = np.einsum("bnk,bnk->bn", to_tgt, to_obj)
    phi = atan2(cross, dot)  # libm's, the same bits on every CPU (numpy's arctan2 is not)
    phi = np.where(phi <= -np.pi, np.pi, phi)  # arctan2 gives -pi for a cross of -0.0: the range is (-pi, pi]
    vel = np.broadcast_to(obj_vel[:, None, :], to_obj.shape)
    v1, v2 = VELOCITY_AXES[frame](vel, robots, np.asarray(center, dtype=float))
    return np.stack([rho, phi, v1, v2], axis=-1)


def add_sensor_noise(inputs: np.ndarray, std, rng: np.random.Generator) -> np.ndarray:
    """Scaled inputs (B, N, 4) seen through Gaussian sensor noise of standard deviation ``std``
    (one number or (B,)) on each scaled input, independent per robot, input and call, clipped
    to [-1, 1] again; what the batched environment and the dm_control suite both apply."""
    std = np.broadcast_to(np.asarray(std, dtype=float), inputs.shape[:1])
    return np.clip(inputs + rng.normal(size=inputs.shape) * std[:, None, None], -1.0, 1.0)


def proprio_inputs(
    params: CableParams, reel_from_home, reel_speed, applied, emf_k, v_max, rng: np.random.Generator
) -> np.ndarray:
    """(B, N, 3) each robot's own reel length from home, reel speed and motor current
    (V - K v) / V_max, scaled, read through :data:`PROPRIO_NOISE` and clipped to [-1, 1]: what
    the batched environment and the dm_control suite hand a ``proprio`` robot past its four
    inputs. Arrays are (B, N); ``emf_k`` and ``v_max`` (B, 1) or numbers."""
    own = np.stack(
        [
            np.asarray(reel_from_home) / params.rho_scale,
            np.asarray(reel_speed) / REEL_SPEED_SCALE,
            (np.asarray(applied) - emf_k * np.asarray(reel_speed)) / v_max,
        ],
        axis=2,
    )
    return np.clip(own + rng.normal(size=own.shape) * np.asarray(PROPRIO_NOISE), -1.0, 1.0)


def input_scales(params: CableParams) -> np.ndarray:
    """The fixed range each input is divided by: (rho, phi, v, v)."""
    return np.array([params.rho_scale, params.phi_scale, params.velocity_scale, params.velocity_scale])


def scaled_inputs(
    params: CableParams, robots, obj_pos, obj_vel, target, frame: str = "world", center=None
) -> np.ndarray:
    """Inputs scaled to [-1, 1] (clipped), shape (B, N, 4): what a controller receives."""
    raw = raw_inputs(
        robots, obj_pos, obj_vel, target, frame=frame, center=params.home_object_position if center is None else center
    )
    return np.clip(raw / input_scales(params), -1.0, 1.0)


#: What no robot may read of its episode, a critic in training may: the columns of
#: :meth:`cable_mj.envs.batch.BatchEnv.episode_physics`.
EPISODE_PHYSICS = ("mass", "noload_speed", "stiffness", "delay", "noise")
