"""Tasks: named ways to draw episodes of the cable system, from the paper's operating point up.

A :class:`Task` is a set of fixed changes to :class:`~cable_mj.params.CableParams` (a faster
motor, a heavier object, targets out to the workspace edge), ranges drawn anew for each episode
(domain randomisation), and what the robots' sensing and actuation add (sensor noise, a control
delay). Every loop reads the same object: the evaluator and the study
(:meth:`Task.draw` + :func:`cable_mj.rollout.run_episodes`), the Gymnasium ids (one per task
and team), the dm_control suite and the trainers. A draw is seeded and returned with its values,
so each episode's physics is recorded with its result.
"""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.params import CableParams


@dataclasses.dataclass(frozen=True)
class EpisodeDraw:
    """What a task drew for ``count`` episodes: a CableParams per episode (None when the physics
    is fixed), control delays and sensor noise (None when zero), and the drawn values by name."""

    physics: list | None
    delay: np.ndarray | None
    noise: np.ndarray | None
    values: dict

    def episode_kwargs(self) -> dict:
        """Keywords for :func:`~cable_mj.rollout.run_episodes` / :meth:`~cable_mj.batch.BatchEnv.reset`."""
        return {"physics": self.physics, "delay": self.delay, "noise": self.noise}

    def rows(self) -> list[dict]:
        """Episode k's drawn values, JSON-ready (empty dicts when nothing is drawn)."""
        count = len(next(iter(self.values.values()))) if self.values else 0
        return [{name: float(v[k]) if v.dtype.kind == "f" else int(v[k]) for name, v in self.values.items()}
                for k in range(count)]


@dataclasses.dataclass(frozen=True)
class Task:
    """A named way to draw episodes; see the module docstring.

    ``overrides``: (field, value) pairs applied to every episode; ``ranges``: (field, low, high)
    drawn uniformly per episode (``log=True`` fields log-uniformly); ``noise``: (low, high)
    standard deviation of the sensor noise on each scaled input, drawn per episode; ``delay``:
    (low, high) control delay in whole periods, drawn per episode; ``why``: why the numbers are
    physically plausible for a cable-and-spool robot (the docs print it)."""

    name: str
    summary: str
    overrides: tuple[tuple[str, float], ...] = ()
    ranges: tuple[tuple[str, float, float], ...] = ()
    log_fields: tuple[str, ...] = ()
    noise: tuple[float, float] = (0.0, 0.0)
    delay: tuple[int, int] = (0, 0)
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
                values[name] = np.exp(rng.uniform(np.log(low), np.log(high), count))
            else:
                values[name] = rng.uniform(low, high, count)
        physics = [params.replace(**{n: float(v[k]) for n, v in values.items()}) for k in range(count)] \
            if values else None
        delay = noise = None
        if self.delay != (0, 0):
            delay = values["delay"] = rng.integers(self.delay[0], self.delay[1] + 1, count)
        if self.noise != (0.0, 0.0):
            noise = values["noise"] = rng.uniform(self.noise[0], self.noise[1], count)
        return EpisodeDraw(physics, delay, noise, values)

    @property
    def varies(self) -> bool:
        """True when episodes differ from each other beyond their targets."""
        return bool(self.ranges) or self.delay != (0, 0) or self.noise != (0.0, 0.0)

    def camel(self) -> str:
        """The task's name in a Gymnasium id: "reach-random" -> "ReachRandom"."""
        return "".join(part.title() for part in self.name.split("-"))


#: Every task, by name. ``reach`` is the paper's operating point.
TASKS = {task.name: task for task in (
    Task("reach", "the paper's operating point: the 20 s reach of SPEC §1-5"),
)}


def get_task(name: str) -> Task:
    """The task called ``name``, or a one-line error listing the tasks."""
    if name not in TASKS:
        raise CableMJError(f"unknown task {name!r}; expected one of {sorted(TASKS)}")
    return TASKS[name]


def standard_rng(task: Task, n_robots: int, split: str) -> np.random.Generator:
    """The generator of a task's standard draws for a scenario split ("train", "validation",
    "test"): fixed per task, split and team size, so every method meets the same episodes."""
    from cable_mj.scenarios import SPLIT_SEEDS

    return np.random.default_rng([SPLIT_SEEDS[split], n_robots, zlib.crc32(task.name.encode())])
