"""Tasks: named ways to draw episodes of the cable system, from the paper's operating point up.

A :class:`Task` is a set of fixed changes to :class:`~cable_mj.physics.params.CableParams` (a faster
motor, a heavier object, targets out to the workspace edge), ranges drawn anew for each episode
(domain randomisation), and what the robots' sensing and actuation add (sensor noise, a control
delay). Every loop reads the same object: the evaluator and the study
(:func:`standard_episodes` + :func:`cable_mj.envs.rollout.run_episodes`), the Gymnasium ids (one per
task and team), the dm_control suite and the trainers. A draw is seeded and returned with its
values, so each episode's physics is recorded with its result.

**The difficulty ladder** (:data:`TASKS`): ``reach`` is the paper's operating point; each other
level moves one thing a real cable-and-spool robot may differ in, far enough that the
hand-written distance servo (:func:`cable_mj.envs.policy.baseline_policy`) fails while the
centralised oracle (:mod:`cable_mj.methods.oracle.planner`) still succeeds; ``reach-random`` draws all of them
per episode. Each task's ``why`` says why its numbers are physically plausible;
``cable-mj ladder`` measures every method on every level. Past the ladder, ``track``
moves the target along a path per episode (:mod:`cable_mj.envs.moving_targets`, scored by :mod:`cable_mj.reports.tracking`).
"""

from __future__ import annotations

import dataclasses
import math
import zlib

import numpy as np

from cable_mj.envs.moving_targets import path, speed_limit
from cable_mj.envs.target_sets import DEFAULT_SIZES, SPLIT_SEEDS, sample_targets, scenario_set
from cable_mj.errors import CableMJError
from cable_mj.physics import libm
from cable_mj.physics.params import CableParams, inside_polygon

#: Longest control delay a row may have, in control periods (a task's ``delay`` range lies within it).
MAX_DELAY = 10


@dataclasses.dataclass(frozen=True)
class EpisodeDraw:
    """What a task drew for ``count`` episodes: a CableParams per episode (None when the physics
    is fixed), control delays and sensor noise (None when zero), the drawn values by name, and
    for a moving target its path per episode (count, K + 1, 2) and when tracking is scored from."""

    physics: list | None
    delay: np.ndarray | None
    noise: np.ndarray | None
    values: dict
    #: Seed of the sensor noise (None: the caller's).
    seed: int | None = None
    paths: np.ndarray | None = None
    track_from_s: float = 0.0

    def episode_kwargs(self) -> dict:
        """Keywords for :func:`~cable_mj.envs.rollout.run_episodes` (for a moving target: with no
        ``targets``, the paths replace them)."""
        kwargs: dict[str, object] = {"physics": self.physics, "delay": self.delay, "noise": self.noise}
        if self.paths is not None:
            kwargs.update(paths=self.paths, track_from_s=self.track_from_s)
        return kwargs if self.seed is None else {**kwargs, "seed": self.seed}

    def head(self, count: int | None) -> EpisodeDraw:
        """The first ``count`` episodes' draws (all when None): the same values those episodes
        have in the full draw."""
        if count is None:
            return self

        def cut(a):
            return None if a is None else a[:count]

        return dataclasses.replace(
            self,
            physics=cut(self.physics),
            delay=cut(self.delay),
            noise=cut(self.noise),
            values={k: v[:count] for k, v in self.values.items()},
            paths=cut(self.paths),
        )

    def rows(self) -> list[dict]:
        """Episode k's drawn values, JSON-ready (empty dicts when nothing is drawn)."""
        count = len(next(iter(self.values.values()))) if self.values else 0
        return [
            {name: float(v[k]) if v.dtype.kind == "f" else int(v[k]) for name, v in self.values.items()}
            for k in range(count)
        ]


@dataclasses.dataclass(frozen=True)
class Task:
    """A named way to draw episodes; see the module docstring.

    ``overrides``: (field, value) pairs applied to every episode; ``ranges``: (field, low, high)
    drawn uniformly per episode (``log=True`` fields log-uniformly); ``noise``: (low, high)
    standard deviation of the sensor noise on each scaled input, drawn per episode; ``delay``:
    (low, high) control delay in whole periods, drawn per episode; ``target_inner_scale``:
    targets are drawn from the workspace minus the polygon shrunk to this scale about the start
    (0: the whole workspace; the workspace itself is ``workspace_scale``); ``paths``: shapes of
    a moving target (:data:`cable_mj.envs.moving_targets.SHAPES`), one drawn per episode with a speed uniform
    in ``speed`` (fractions of :func:`cable_mj.envs.moving_targets.speed_limit`), tracking scored from
    ``settle_s``; ``why``: why the numbers are physically plausible for a cable-and-spool robot
    (the docs print it)."""

    name: str
    summary: str
    overrides: tuple[tuple[str, float], ...] = ()
    ranges: tuple[tuple[str, float, float], ...] = ()
    log_fields: tuple[str, ...] = ()
    noise: tuple[float, float] = (0.0, 0.0)
    delay: tuple[int, int] = (0, 0)
    target_inner_scale: float = 0.0
    paths: tuple[str, ...] = ()
    speed: tuple[float, float] = (0.0, 0.0)
    settle_s: float = 0.0
    why: str = ""

    def params(self, n_robots: int = 3, robot_positions=None, **fields) -> CableParams:
        """The nominal system of this task: CableParams with the task's fixed changes (the centre
        of each range is not applied: ranges only vary per episode)."""
        return CableParams(n_robots=n_robots, robot_positions=robot_positions, **{**fields, **dict(self.overrides)})

    def draw(self, params: CableParams, count: int, rng: np.random.Generator) -> EpisodeDraw:
        """``count`` episodes' physics, delays and noise, from ``rng`` (a seeded Generator)."""
        values: dict[str, np.ndarray] = {}
        for name, low, high in self.ranges:
            if name in self.log_fields:
                values[name] = libm.exp(rng.uniform(math.log(low), math.log(high), count))  # libm: any CPU's bits
            else:
                values[name] = rng.uniform(low, high, count)
        physics = (
            [params.replace(**{n: float(v[k]) for n, v in values.items()}) for k in range(count)] if values else None
        )
        delay = noise = None
        if self.delay != (0, 0):
            delay = values["delay"] = rng.integers(self.delay[0], self.delay[1] + 1, count)
        if self.noise != (0.0, 0.0):
            noise = values["noise"] = rng.uniform(self.noise[0], self.noise[1], count)
        if not self.paths:
            return EpisodeDraw(physics, delay, noise, values)
        shape = values["shape"] = rng.integers(len(self.paths), size=count)  # index into ``paths``
        speed = values["speed_ms"] = speed_limit(params) * rng.uniform(self.speed[0], self.speed[1], count)
        paths = np.array([path(params, self.paths[k], v, rng) for k, v in zip(shape, speed)])
        return EpisodeDraw(physics, delay, noise, values, paths=paths, track_from_s=self.settle_s)

    def sample_targets(self, params: CableParams, count: int, rng) -> np.ndarray:
        """``count`` targets uniform over the task's target region of ``params``' workspace,
        from ``rng`` (a Generator or a seed)."""
        rng = np.random.default_rng(rng)
        if not self.target_inner_scale:
            return sample_targets(params, count, rng)
        home = params.home_object_position
        inner = home + self.target_inner_scale / params.workspace_scale * (params.workspace - home)
        out = np.empty((0, 2))
        while len(out) < count:
            cand = sample_targets(params, 2 * (count - len(out)) + 16, rng)
            out = np.concatenate([out, cand[~inside_polygon(inner, cand)]])
        return out[:count]

    @property
    def varies(self) -> bool:
        """True when episodes differ from each other beyond their targets."""
        return bool(self.ranges) or self.delay != (0, 0) or self.noise != (0.0, 0.0) or bool(self.paths)

    def camel(self) -> str:
        """The task's name in a Gymnasium id: "reach-random" -> "ReachRandom"."""
        return "".join(part.title() for part in self.name.split("-"))


#: Every task, by name: ``reach`` is the paper's operating point, then the ladder.
TASKS = {
    task.name: task
    for task in (
        Task("reach", "the paper's operating point: the 20 s reach of docs/protocol.md"),
        Task(
            "reach-fast",
            "fast motors: 2.5 m/s no-load cable speed (25x the paper's), same 300 N stall force",
            overrides=(("noload_speed", 2.5),),
            why="The paper's motor is a 195 rpm gear motor on a 12.5 mm spool (0.1 m/s). A 12 V motor "
            "behind a ~1:3 gearbox instead turns ~3800 rpm, 2.5 m/s at the cable; keeping the 300 N "
            "stall force makes it a ~190 W (peak mechanical power F v / 4) motor, the size of an RS-775 "
            "class brushed motor. Its back-EMF damping drops 25x (120 N s/m), so every volt of "
            "error moves the reel 0.2 m/s: a 20 ms control period is long.",
        ),
        Task(
            "reach-heavy",
            "a heavy object: 0.5 kg instead of 10 g",
            overrides=(("mass", 0.5),),
            why="A 0.5 kg payload (a full mug, a tool, a small parcel) on a low-friction table; the cables "
            "and motors are unchanged, and 0.5 kg needs ~1 N of the ~48 N cable tension to accelerate "
            "at 2 m/s^2. The object's mode on its cables drops from ~27 Hz (N = 3; above the 25 Hz "
            "Nyquist rate of the 50 Hz control, where it can only be left alone) to ~4 Hz, inside the "
            "controllers' band, where a law without velocity damping pumps it up.",
        ),
        Task(
            "reach-edge",
            "targets out to the workspace edge: the ring between 0.8 and 0.9 of the robot polygon",
            overrides=(("workspace_scale", 0.9),),
            target_inner_scale=0.8,
            why="The paper draws targets in the polygon shrunk by 0.8; the robots' bodies (3 cm) and the "
            "object (1.5 cm) still clear each other out to 0.9 (5 cm from a pulley at a vertex). In "
            "this ring one cable pulls nearly against another and the far cables must go nearly "
            "slack (N = 3, edge midpoint: the far tension is 0.12 of the near ones), so the reels "
            "travel far and controllers meet inputs they never saw in the 0.8 workspace.",
        ),
        Task(
            "reach-noisy",
            "sensor noise (std 0.005-0.015 per scaled input) and a 1-3 period control delay",
            noise=(0.005, 0.015),
            delay=(1, 3),
            why="The robots localise the object with an overhead camera: a few pixels of a VGA camera "
            "over a 1.2 m table, with motion blur, is 2.5-7.5 mm std in rho (0.005-0.015 of its 0.5 m "
            "scale; the same std on the scaled angle and velocities), and exposure, "
            "image processing and the radio link to the motor drivers add 20-60 ms of latency (1-3 "
            "control periods) between the scene and the voltage.",
        ),
        Task(
            "reach-random",
            "domain randomisation: mass, motor speed, cable stiffness, noise, delay drawn "
            "per episode, targets out to the edge",
            overrides=(("workspace_scale", 0.9),),
            ranges=(("mass", 0.01, 0.5), ("noload_speed", 0.1, 2.5), ("stiffness", 76.4, 114.6)),
            log_fields=("mass", "noload_speed"),
            noise=(0.0, 0.015),
            delay=(0, 3),
            why="One controller for every robot of the ladder: mass (log-uniform 10 g - 0.5 kg) and "
            "motor speed (log-uniform 0.1 - 2.5 m/s) span reach, reach-heavy and reach-fast; the "
            "stiffness +-20 % of 95.5 N/m (cable batches and wear); noise and delay span reach and "
            "reach-noisy; targets anywhere in the 0.9 workspace, edge ring included. Log-uniform "
            "because mass and speed act through ratios (frequencies, time constants).",
        ),
        Task(
            "track",
            "a moving target: circle, figure-eight or random waypoints, at 20-80 % of the motors' "
            "speed limit; tracking error scored after 5 s",
            paths=("circle", "figure-eight", "waypoints"),
            speed=(0.2, 0.8),
            settle_s=5.0,
            why="the speed limit is the one spool that reels straight in at 12 V against the home tension "
            "(cable_mj.envs.moving_targets); 80 % of it leaves headroom for the higher tension off centre, and 5 s is "
            "the time a reach from the centre to the path takes at the shipped controllers' pace",
        ),
    )
}


#: The difficulty ladder: the fixed-target tasks (``track`` scores tracking, not arrival).
LADDER = tuple(name for name, task in TASKS.items() if not task.paths)


def get_task(name: str) -> Task:
    """The task called ``name``, or a one-line error listing the tasks."""
    if name not in TASKS:
        raise CableMJError(f"unknown task {name!r}; expected one of {sorted(TASKS)}")
    return TASKS[name]


def standard_rng(task: Task, n_robots: int, split: str, stream: int = 0) -> np.random.Generator:
    """The generator of a task's standard draws for a scenario split ("train", "validation",
    "test"): fixed per task, split and team size, so every method meets the same episodes.
    ``stream`` 0 draws the physics, 1 the targets of a task with its own target region."""
    if split not in SPLIT_SEEDS:
        raise CableMJError(f"unknown scenario split {split!r}; expected one of {sorted(SPLIT_SEEDS)}")
    key = [SPLIT_SEEDS[split], n_robots, zlib.crc32(task.name.encode())]
    return np.random.default_rng(key + [stream] if stream else key)


def standard_targets(task: Task, params: CableParams, split: str, count: int | None = None) -> np.ndarray:
    """A task's standard targets of a split: the paper's scenario sets (:func:`scenario_set`)
    unless the task has its own target region."""
    if not task.target_inner_scale:
        return scenario_set(params, split, count)
    count = DEFAULT_SIZES[split] if count is None else count
    return task.sample_targets(params, count, standard_rng(task, params.n_robots, split, stream=1))


def episode_draw(
    task: Task, params: CableParams, count: int, split: str = "test", seed: int | None = None
) -> EpisodeDraw:
    """A task's per-episode draws (physics, delay, sensor noise, paths) for ``count`` episodes,
    every one a function of a stated seed: ``seed`` None gives the split's standard draws (what
    every method of a study meets, the noise seeded by the split), an int draws of its own, the
    physics and the noise both from that seed (mixed with the team size and the task)."""
    if seed is None:
        rng, noise_seed = standard_rng(task, params.n_robots, split), SPLIT_SEEDS[split]
    else:
        rng, noise_seed = np.random.default_rng([seed, params.n_robots, zlib.crc32(task.name.encode())]), seed
    draw = task.draw(params, count, rng)
    return dataclasses.replace(draw, seed=noise_seed if draw.noise is not None else None)


def standard_episodes(
    task: Task, params: CableParams, split: str, count: int | None = None
) -> tuple[np.ndarray, EpisodeDraw]:
    """The targets and draws every method of a study meets on a task's split."""
    targets = standard_targets(task, params, split, count)
    return targets, episode_draw(task, params, len(targets), split)
