"""One source of truth for the physical system (docs/physics.md): every default lives here.

The MJCF generator, the analytic twin, the dm_control suite and the evaluator all read a
:class:`CableParams`; a committed model file records the parameters it was built from.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cached_property

import numpy as np

from cable_mj.errors import CableMJError


@dataclasses.dataclass(frozen=True)
class CableParams:
    """Physical and simulation parameters of an N-robot cable system.

    Units are SI. Sources: (paper) the IJAIA 2019 seed, (course) UC AEEM 6117, (Frontiers)
    Sathyan, Cohen & Ma 2020, (ours) this project's choice; see docs/physics.md.
    """

    n_robots: int = 3
    #: Circumradius of the regular robot polygon, m (paper).
    radius: float = 0.5
    #: Optional explicit robot positions, ((x, y), ...) in m; overrides ``n_robots``/``radius``
    #: layout (Frontiers irregular layouts). Must surround the origin.
    robot_positions: tuple[tuple[float, float], ...] | None = None
    #: Object mass, kg (course).
    mass: float = 0.01
    #: Cable stiffness, N/m (course).
    stiffness: float = 95.54
    #: Cable rest length, m: slack below it (course; paper "1-2 m").
    rest_length: float = 1.0
    #: Cable breaks when stretched beyond this length, m (paper).
    break_length: float = 2.0
    #: Cable length of every robot at the start, m (ours: mid-way between slack and break).
    initial_cable_length: float = 1.5
    #: Motor voltage limit, V (ours).
    max_voltage: float = 12.0
    #: Motor stall force at max voltage, as seen at the cable, N (ours, from Frontiers' motor).
    stall_force: float = 300.0
    #: Motor no-load cable speed at max voltage, m/s (ours, from Frontiers' 195 rpm, 12.5 mm spool).
    noload_speed: float = 0.1
    #: Spool inertia reflected to the cable, kg (ours).
    reel_mass: float = 0.05
    #: Shortest cable length a spool can hold, m: its travel limit, so the reel never reaches
    #: its exit pulley (ours). Only a releasing controller with a slack cable gets there.
    reel_min: float = 0.05
    #: Longest cable length a spool can hold, m (ours; a cable breaks well before this).
    reel_max: float = 2.0
    #: Optional viscous table resistance on the object, N s/m (default 0, frictionless).
    table_damping: float = 0.0
    #: Physics time step, s (at most 1 ms).
    timestep: float = 0.001
    #: Controller period, s; voltages are held in between (ours, within the 10-50 ms the paper's hardware allows).
    control_period: float = 0.02
    #: Episode length, s (paper).
    episode_s: float = 20.0
    #: Arrival radius around the target, m (Robotica, Frontiers).
    arrival_radius: float = 0.02
    #: Success needs the object within ``arrival_radius`` for this last stretch, s (ours).
    hold_s: float = 1.0
    #: Targets lie in the robot polygon shrunk by this factor about the start point (ours).
    workspace_scale: float = 0.8
    #: Input scaling to [-1, 1] (ours): rho by this many m, phi by this many rad, velocity by
    #: this many m/s; values beyond are clipped.
    rho_scale: float = 0.5
    phi_scale: float = math.pi / 2
    velocity_scale: float = 0.2

    def __post_init__(self) -> None:
        if self.robot_positions is not None:
            object.__setattr__(self, "robot_positions", _positions(self.robot_positions))
            object.__setattr__(self, "n_robots", len(self.robot_positions))
        if (
            not isinstance(self.n_robots, (int, np.integer))
            or isinstance(self.n_robots, bool)
            or not 3 <= self.n_robots <= MAX_ROBOTS
        ):
            raise CableMJError(f"n_robots must be an integer >= 3 and at most {MAX_ROBOTS}, got {self.n_robots!r}")
        object.__setattr__(self, "n_robots", int(self.n_robots))
        positive = (
            "radius",
            "mass",
            "stiffness",
            "rest_length",
            "break_length",
            "max_voltage",
            "stall_force",
            "noload_speed",
            "reel_mass",
            "reel_min",
            "reel_max",
            "timestep",
            "control_period",
            "episode_s",
            "arrival_radius",
            "workspace_scale",
            "rho_scale",
            "phi_scale",
            "velocity_scale",
        )
        for name in positive + ("initial_cable_length", "table_damping", "hold_s"):
            value = getattr(self, name)
            if not (
                isinstance(value, (int, float, np.floating, np.integer))
                and not isinstance(value, bool)
                and math.isfinite(value)
            ):
                raise CableMJError(f"{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in positive:
            if getattr(self, name) <= 0:
                raise CableMJError(f"{name} must be a positive finite number, got {getattr(self, name)!r}")
        for name in positive + ("initial_cable_length", "table_damping"):
            value = getattr(self, name)
            if value > MAGNITUDE[1] or 0 < value < MAGNITUDE[0]:
                raise CableMJError(f"{name} must lie in [{MAGNITUDE[0]:g}, {MAGNITUDE[1]:g}] (SI units), got {value!r}")
        if self.table_damping < 0:
            raise CableMJError(f"table_damping must be >= 0, got {self.table_damping!r}")
        if not self.rest_length < self.initial_cable_length < self.break_length:
            raise CableMJError(
                f"initial_cable_length must lie between rest_length and break_length, got "
                f"{self.initial_cable_length} not in ({self.rest_length}, {self.break_length})"
            )
        if self.timestep > 0.001:
            raise CableMJError(f"timestep must be at most 1 ms, got {self.timestep}")
        _whole(self.control_period, self.timestep, "control_period", "timesteps")
        _whole(self.episode_s, self.control_period, "episode_s", "control periods")
        if not 0 <= self.hold_s <= self.episode_s:
            raise CableMJError(f"hold_s must lie in [0, episode_s = {self.episode_s}], got {self.hold_s}")
        _whole(self.hold_s, self.timestep, "hold_s", "timesteps", allow_zero=True)
        if not 0 < self.workspace_scale <= 1:
            raise CableMJError(f"workspace_scale must lie in (0, 1], got {self.workspace_scale}")
        if not self.reel_min < self.reel_max:
            raise CableMJError(f"reel_max must exceed reel_min, got reel_min {self.reel_min}, reel_max {self.reel_max}")
        with np.errstate(over="ignore", invalid="ignore"):  # absurd sizes overflow to inf: refused below
            _check_layout(self.robots, self.home_object_position, regular=self.is_regular)
            reels = self.home_reel_lengths
        if not np.all(np.isfinite(reels)) or np.any(reels <= self.reel_min):
            raise CableMJError("a robot is too far from the start point for a 1.5 m cable; bring the robots closer")
        if np.any(self.home_reel_lengths >= self.reel_max):
            raise CableMJError(
                f"at home a spool would hold {self.home_reel_lengths.max():.3f} m of cable, beyond "
                f"reel_max {self.reel_max}; raise reel_max or move the robots out"
            )

    # -- derived quantities -------------------------------------------------------------------
    @cached_property
    def robots(self) -> np.ndarray:
        """Robot (exit pulley) positions, shape (N, 2). Robot 0 at 90 deg, then counter-clockwise."""
        if self.robot_positions is not None:
            return np.array(self.robot_positions, dtype=float)
        angles = math.pi / 2 + 2 * math.pi * np.arange(self.n_robots) / self.n_robots
        return self.radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)

    @property
    def is_regular(self) -> bool:
        return self.robot_positions is None

    @cached_property
    def home_object_position(self) -> np.ndarray:
        """Equilibrium of equal-tension cables: the point where the unit vectors to the robots
        sum to zero (the geometric median; the origin for a regular polygon)."""
        if self.is_regular:
            return np.zeros(2)
        return _geometric_median(self.robots)

    @cached_property
    def home_reel_lengths(self) -> np.ndarray:
        """Cable held in each spool at home, m, so that every cable is ``initial_cable_length``."""
        reach = np.linalg.norm(self.robots - self.home_object_position, axis=1)
        return self.initial_cable_length - reach

    @property
    def motor_gain(self) -> float:
        """Motor force per volt at zero speed, N/V."""
        return self.stall_force / self.max_voltage

    @property
    def motor_damping(self) -> float:
        """Back-EMF damping as seen at the cable, N s/m."""
        return self.stall_force / self.noload_speed

    @property
    def hold_voltage(self) -> float:
        """Voltage that holds a spool still against the home tension."""
        tension = self.stiffness * (self.initial_cable_length - self.rest_length)
        return tension / self.motor_gain

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_period / self.timestep))

    @property
    def n_control_steps(self) -> int:
        return int(round(self.episode_s / self.control_period))

    @property
    def n_physics_steps(self) -> int:
        return self.n_control_steps * self.substeps

    @cached_property
    def workspace(self) -> np.ndarray:
        """Vertices (counter-clockwise) of the target region: the robots' convex hull shrunk by
        ``workspace_scale`` about the object's start point."""
        hull = _convex_hull(self.robots)
        home = self.home_object_position
        return home + self.workspace_scale * (hull - home)

    def replace(self, **changes) -> CableParams:
        return dataclasses.replace(self, **changes)

    def with_episode(self, seconds: float) -> CableParams:
        """The same system over an episode of ``seconds``; a hold window longer than that
        episode shrinks to it (every other value must already fit)."""
        return self.replace(episode_s=seconds, hold_s=min(self.hold_s, seconds))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


#: Largest team. A regular polygon of 0.5 m holds up to 157 robots 2 cm apart; a thousand need a
#: circle of 3.2 m or more and softer cables, so that the object on them rings no faster than on
#: a hundred and the 1 ms step stays stable (benchmarks/bench_scale.py runs such a team).
MAX_ROBOTS = 1000
#: Range of every physical magnitude (SI units): twelve decades around the system's sizes, so
#: an overflow or underflow in the physics cannot come from a typo in ``--set``.
MAGNITUDE = (1e-6, 1e6)
#: Degenerate layouts (the stated criterion): robots closer than MIN_ROBOT_SPACING to each other,
#: or a start point closer than MIN_CLEARANCE to a robot or to an edge of the robots' convex hull
#: (the object could then barely move toward that side before its cables line up).
MIN_ROBOT_SPACING = 0.02
MIN_CLEARANCE = 0.05


def _positions(value) -> tuple[tuple[float, float], ...]:
    """Explicit robot positions as a tuple of (x, y) floats, or a one-line error."""

    def number(v):
        return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)

    try:
        rows = [tuple(p) for p in value]
    except TypeError:
        raise CableMJError("robot_positions must be a list of (x, y) pairs") from None
    if not all(len(p) == 2 and all(number(v) for v in p) for p in rows):
        raise CableMJError("robot_positions must be a list of (x, y) pairs of numbers")
    pos = np.array(rows, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(pos)):
        raise CableMJError("robot_positions must be finite numbers")
    if not 3 <= len(pos) <= MAX_ROBOTS:
        raise CableMJError(f"robot_positions must place 3..{MAX_ROBOTS} robots, got {len(pos)}")
    return tuple(map(tuple, pos.tolist()))


def _whole(value: float, unit: float, name: str, units: str, allow_zero: bool = False) -> None:
    ratio = value / unit
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or (round(ratio) < 1 and not allow_zero):
        raise CableMJError(f"{name} {value} is not a whole number (>= 1) of {units} of {unit} s")


def _check_layout(robots: np.ndarray, home: np.ndarray, regular: bool) -> None:
    """Reject degenerate layouts by the criterion stated at MIN_ROBOT_SPACING."""
    gaps = np.linalg.norm(robots[:, None] - robots[None], axis=-1)[np.triu_indices(len(robots), 1)]
    if gaps.min() < MIN_ROBOT_SPACING:
        raise CableMJError(
            f"two robots stand {gaps.min():.4f} m apart; robots must be at least {MIN_ROBOT_SPACING} m apart"
        )
    if not regular and not _surrounds(robots, home):
        raise CableMJError("robot_positions must surround the object's start point (their convex hull must contain it)")
    hull = _convex_hull(robots)
    edge = np.roll(hull, -1, axis=0) - hull
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / np.linalg.norm(edge, axis=1, keepdims=True)
    clearance = min(
        float(np.min(-np.einsum("kj,kj->k", home - hull, normal))), float(np.linalg.norm(robots - home, axis=1).min())
    )
    if clearance < MIN_CLEARANCE:
        raise CableMJError(
            f"the object's start point is {clearance:.4f} m from a robot or from the line between two "
            f"robots; the layout must leave at least {MIN_CLEARANCE} m all round"
        )


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, dtype=float)))

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def inside_polygon(polygon: np.ndarray, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """True for each point strictly inside a counter-clockwise convex polygon (by ``margin`` m)."""
    points = np.atleast_2d(points)
    a, b = polygon, np.roll(polygon, -1, axis=0)
    edge = b - a
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / np.linalg.norm(edge, axis=1, keepdims=True)
    # outward normal for CCW polygons; distance inside = -(p - a) . n
    depth = -np.einsum("pkj,kj->pk", points[:, None, :] - a[None], normal)
    return np.all(depth > margin, axis=1)


def _surrounds(robots: np.ndarray, point: np.ndarray) -> bool:
    hull = _convex_hull(robots)
    return len(hull) >= 3 and bool(inside_polygon(hull, point[None], margin=1e-6)[0])


def _geometric_median(points: np.ndarray, iterations: int = 500) -> np.ndarray:
    """Weiszfeld's iteration from the centroid."""
    x = points.mean(axis=0)
    for _ in range(iterations):
        d = np.linalg.norm(points - x, axis=1)
        if np.any(d < 1e-12):
            break
        w = 1.0 / d
        x_new = (points * w[:, None]).sum(axis=0) / w.sum()
        if np.linalg.norm(x_new - x) < 1e-15:
            x = x_new
            break
        x = x_new
    return x
