"""Cable domains: N robots reel elastic cables to bring one object to a target (docs/physics.md, docs/protocol.md).

Three domains share the tasks of :data:`cable_mj.envs.tasks.TASKS` (``reach``, the paper's, and the
difficulty ladder ``reach-fast``, ``reach-heavy``, ``reach-edge``, ``reach-noisy``,
``reach-random``):

* ``cable3`` and ``cable5``: the paper's regular 3- and 5-robot teams;
* ``cable``: any team, ``task_kwargs={"n_robots": 7}`` or ``{"robot_positions": [[x, y], ...]}``.

Every factory also takes ``targets`` (a list of [x, y], cycled one per episode; default: one
target per episode drawn from the task's target region with ``random``), ``time_limit`` (s,
default ``params.episode_s``), ``random``, ``observations`` (the observation set: ``"paper"``,
the default, or ``"proprio"``: each robot's rows of ``inputs`` and ``inputs_robot_frame`` gain
its own reel length, reel speed and motor current, :func:`cable_mj.envs.observations.proprio_inputs`,
as the batched environment's do), ``environment_kwargs`` (passed to
``control.Environment``) and any other :class:`CableParams` field as a keyword
(e.g. ``table_damping=0.1``). The control step is ``params.control_period`` (20 physics steps).

The episode loop is the evaluator's (docs/protocol.md): start at ``home``; each control step the
action (volts, clipped to the motor range) is held for ``substeps`` physics steps; a cable
longer than ``break_length`` after any physics step ends the episode there (discount 0).
A task's per-episode draws act as in :class:`cable_mj.envs.batch.BatchEnv`, through the same code:
drawn physics is compiled into the model at each reset (:meth:`Physics.set_params`), the
control delay is ``kernels.command``'s queue (the motor holds the episode's hold voltage until
the first command arrives), and the sensor noise is
:func:`cable_mj.envs.observations.add_sensor_noise` on the robots' inputs (``inputs`` and
``inputs_robot_frame``, drawn independently; ``object_position``, ``object_velocity`` and
``target`` stay the true state, for critics). ``physics.params`` is the episode's system and
``task.draw_values`` what was drawn for it.
"""

from __future__ import annotations

import collections

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.mujoco.wrapper import core
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers, rewards

from cable_mj.envs.batch import progress_reward
from cable_mj.envs.observations import (
    OBSERVATION_KEYS,
    PROPRIO_SEED,
    add_sensor_noise,
    check_observations,
    proprio_inputs,
    scaled_inputs,
)
from cable_mj.envs.perturbations import NEVER
from cable_mj.envs.target_sets import check_targets
from cable_mj.envs.tasks import MAX_DELAY, TASKS, Task
from cable_mj.errors import CableMJError
from cable_mj.physics import kernels
from cable_mj.physics.model import build_model
from cable_mj.physics.params import CableParams
from cable_mj.physics.twin import check_volts

HOME_KEY = "home"
#: The object's colour on target when the reward is visualised.
REACHED_RGBA = (0.2, 0.8, 0.3, 1.0)


class Physics(mujoco.Physics):
    """The cable system with named accessors and a break check after every physics step."""

    params: CableParams

    @classmethod
    def from_params(cls, params: CableParams) -> Physics:
        """Physics compiled straight from the ``MjSpec`` (full precision, no XML round trip)."""
        physics = cls.from_model(core.MjModel(build_model(params)))
        physics.params = params
        physics._index()
        return physics

    def _index(self) -> None:
        """Cache qpos addresses and robot positions: the per-physics-step break check uses them."""
        n = self.params.n_robots
        adr = self.named.model.jnt_qposadr
        self._obj_adr = np.array([adr["object_x"], adr["object_y"]])
        self._reel_adr = np.array([adr[f"reel{i}"] for i in range(n)])
        self._robots = np.array([self.named.model.body_pos[f"robot{i}"][:2] for i in range(n)])
        self._break_time: float | None = None

    def set_params(self, params: CableParams) -> None:
        """Run ``params`` from the next reset on: the model compiled for them is copied into this
        one array by array (a drawn episode changes numbers, never the model's structure)."""
        if params == self.params:
            return
        fresh = build_model(params)
        model = self.model.ptr
        for name in dir(fresh):
            value = getattr(fresh, name)
            if not name.startswith("_") and isinstance(value, np.ndarray):
                getattr(model, name)[...] = value
        self.params = params
        self._index()

    def copy(self, share_model=False):
        """A copy that keeps the parameters and the break record."""
        new = super().copy(share_model=share_model)
        new.params = self.params
        new._index()
        new._break_time = self._break_time
        return new

    def reset(self, keyframe_id=None):
        self._break_time = None
        super().reset(keyframe_id)

    def step(self, nstep: int = 1) -> None:
        """Advance up to ``nstep`` physics steps, one at a time, and stop at the first step after
        which a cable is longer than ``break_length``: the episode ends at that instant.

        Each step is a full ``mj_step`` whatever ``legacy_step`` says (the twin's and the
        evaluator's step); a closing ``mj_step1`` keeps derived quantities current."""
        model, data = self.model.ptr, self.data.ptr
        with self.check_invalid_state():
            for _ in range(nstep):
                if self._break_time is not None:
                    break
                mj.mj_step(model, data)
                if self.cable_lengths().max() > self.params.break_length:
                    self._break_time = self._step_count() * self.params.timestep
            mj.mj_step1(model, data)

    # -- named state --------------------------------------------------------------------------
    def object_position(self) -> np.ndarray:
        return self.data.qpos[self._obj_adr].copy()

    def object_velocity(self) -> np.ndarray:
        return self.data.qvel[self._obj_adr].copy()

    def reel_positions(self) -> np.ndarray:
        """p_i, the cable each spool holds, m."""
        return self.data.qpos[self._reel_adr].copy()

    def reel_velocities(self) -> np.ndarray:
        """dp_i/dt, m/s."""
        return self.data.qvel[self._reel_adr].copy()

    def robot_positions(self) -> np.ndarray:
        return self._robots.copy()

    def cable_lengths(self) -> np.ndarray:
        """ell_i = |r_i - r_B| + p_i (docs/physics.md), from qpos, so it is current after every step."""
        qpos = self.data.qpos
        return np.linalg.norm(self._robots - qpos[self._obj_adr], axis=1) + qpos[self._reel_adr]

    def tensions(self) -> np.ndarray:
        """Hooke's law on taut cables, zero when slack, N."""
        stretch = self.cable_lengths() - self.params.rest_length
        return self.params.stiffness * np.maximum(stretch, 0.0)

    def _step_count(self) -> int:
        """Physics steps since reset; the evaluator's t_j = j * h, free of summed rounding."""
        return round(self.data.time / self.params.timestep)

    def voltages(self) -> np.ndarray:
        return self.data.ctrl.copy()

    def broken(self) -> bool:
        return self._break_time is not None

    def break_time(self) -> float | None:
        """Simulation time of the physics step after which a cable first broke, or None."""
        return self._break_time

    def target(self) -> np.ndarray:
        return self.named.data.mocap_pos["target"][:2].copy()

    def set_target(self, xy) -> None:
        """Move the mocap ``target`` body (its height stays the model's)."""
        self.named.data.mocap_pos["target"][:2] = xy

    def distance_to_target(self) -> float:
        return float(np.linalg.norm(self.object_position() - self.target()))


class Reach(base.Task):
    """Bring the object to the target; reward Eqn 3, the distance gained over the control step.

    ``task`` (a :class:`~cable_mj.envs.tasks.Task`) says what each episode draws; ``params`` is the
    nominal system (the task's fixed changes applied)."""

    def __init__(
        self, params: CableParams, targets=None, random=None, task: Task = TASKS["reach"], observations: str = "paper"
    ):
        """``targets``: (K, 2) scenario list cycled per episode, or None to sample one per episode."""
        self.params, self.level = params, task
        self.observations = check_observations(observations)
        # the proprio readings' noise, seeded as the batched environment's (it draws nothing of ``random``)
        self._proprio_rng = np.random.default_rng(PROPRIO_SEED)
        self._targets = None if targets is None else check_targets(params, targets)
        self._episode = 0
        self._dist_before = 0.0
        self._object_rgba = None
        self.draw_values: dict = {}
        n = params.n_robots
        # the motor command line of kernels.command, for one row (its effort sums go unused)
        self._queue, self._applied = np.zeros((MAX_DELAY + 1, 1, n)), np.zeros((n, 1))
        self._steps, self._delay = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
        self._hold, self._noise = np.zeros(1), 0.0
        self._noise_rng = np.random.default_rng(0)  # replaced at each reset, from the task's random state
        self._path = None  # a moving target's position per control period (the track task)
        super().__init__(random=random)

    def next_target(self) -> np.ndarray:
        """The scenario list in order, or a fresh seeded draw from the task's target region."""
        if self._targets is not None:
            target = self._targets[self._episode % len(self._targets)]
        else:
            target = self.level.sample_targets(self.params, 1, int(self.random.randint(2**31)))[0]
        self._episode += 1
        return target

    def initialize_episode(self, physics: Physics) -> None:
        """This episode's draws (physics, delay, noise), then the home keyframe (hold voltage, at
        rest) and the target."""
        target = self.next_target()
        episode = self.params
        if self.level.varies:
            draw = self.level.draw(self.params, 1, np.random.default_rng(int(self.random.randint(2**31))))
            episode = self.params if draw.physics is None else draw.physics[0]
            self.draw_values = draw.rows()[0]
            self._delay[:] = 0 if draw.delay is None else draw.delay
            self._noise = 0.0 if draw.noise is None else float(draw.noise[0])
            self._noise_rng = np.random.default_rng(int(self.random.randint(2**31)))
            self._path = None if draw.paths is None else draw.paths[0]
            target = target if self._path is None else self._path[0]
        physics.set_params(episode)
        physics.reset(keyframe_id=physics.model.name2id(HOME_KEY, "key"))
        physics.set_target(target)
        physics.forward()
        self._steps[:], self._hold[:] = 0, episode.hold_voltage
        self._applied[:] = episode.hold_voltage
        self._dist_before = self._dist_after = physics.distance_to_target()  # no progress yet: the reward at reset is 0
        super().initialize_episode(physics)

    def before_step(self, action, physics: Physics) -> None:
        """Reject NaN/inf; clip to the motor range and delay as the batched environment does;
        remember the distance Eqn 3 starts from."""
        volts = check_volts(action, (self.params.n_robots,))
        self._dist_before = physics.distance_to_target()
        n, unused = self.params.n_robots, np.zeros(1)
        kernels.command(
            0,
            1,
            volts[None],
            np.array([self.params.max_voltage]),
            np.full((1, n), NEVER),  # every motor on
            self._delay,
            self._queue,
            self._steps,
            np.ones(1, dtype=bool),
            self._hold,
            self.params.n_control_steps + 1,
            self._applied,
            unused,
            np.zeros((1, n)),
            np.zeros((1, n)),
            np.zeros((1, n)),
        )
        self._steps += 1
        physics.set_control(self._applied[:, 0])

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        pos, vel, target = physics.object_position(), physics.object_velocity(), physics.target()
        robots = physics.robot_positions()
        obs = collections.OrderedDict()
        for frame, key in OBSERVATION_KEYS.items():
            inputs = scaled_inputs(self.params, robots, pos[None], vel[None], target[None], frame=frame)
            obs[key] = (add_sensor_noise(inputs, self._noise, self._noise_rng) if self._noise else inputs)[0]
        if self.observations == "proprio":  # a robot's own readings, the same in either frame
            episode = physics.params
            own = proprio_inputs(
                episode,
                (physics.reel_positions() - episode.home_reel_lengths)[None],
                physics.reel_velocities()[None],
                self._applied.T,
                episode.motor_damping / episode.motor_gain,
                episode.max_voltage,
                self._proprio_rng,
            )[0]
            for key in OBSERVATION_KEYS.values():
                obs[key] = np.concatenate([obs[key], own], axis=1)
        obs["object_position"] = pos
        obs["object_velocity"] = vel
        obs["target"] = target
        return obs

    def get_reward(self, physics: Physics) -> float:
        """Eqn 3: |r_BT(t)| - |r_BT(t+1)| across the control step just taken (to the target held
        over it: a moving target has already moved on for the next step)."""
        return float(progress_reward(np.asarray(self._dist_before), np.asarray(self._dist_after)))

    def after_step(self, physics: Physics) -> None:
        """With ``visualize_reward``, colour the object by how close it is to the target (green
        inside the arrival radius, fading to its own colour 10 cm away). dm_control's default
        colours a [0, 1] reward; Eqn 3 is a signed distance, so closeness is shown instead.
        A moving target then moves to where it is for the next period (what the robots see next)."""
        self._dist_after = physics.distance_to_target()
        if self._path is not None:
            physics.set_target(self._path[min(int(self._steps[0]), len(self._path) - 1)])
        if self.visualize_reward:
            close = rewards.tolerance(
                physics.distance_to_target(), bounds=(0.0, self.params.arrival_radius), margin=0.1, sigmoid="linear"
            )
            rgba = physics.named.model.mat_rgba
            if self._object_rgba is None:
                self._object_rgba = rgba["object"].copy()
            rgba["object"] = close * np.array(REACHED_RGBA) + (1.0 - close) * self._object_rgba

    def get_termination(self, physics: Physics):
        return 0.0 if physics.broken() else None


def make_environment(
    params: CableParams,
    targets=None,
    time_limit=None,
    random=None,
    environment_kwargs=None,
    task: Task = TASKS["reach"],
    observations: str = "paper",
) -> control.Environment:
    """A ``task`` environment for any :class:`CableParams` (the task's nominal system);
    every domain factory ends here. ``time_limit`` (s) must be a positive whole number of control
    periods (dm_control would otherwise round it silently)."""
    if time_limit is not None:
        try:
            params.with_episode(time_limit)
        except (CableMJError, TypeError):
            raise CableMJError(
                f"time_limit must be a positive whole number of {params.control_period} s control "
                f"periods, got {time_limit!r}"
            ) from None
    physics = Physics.from_params(params)
    task = Reach(params, targets=targets, random=random, task=task, observations=observations)
    return control.Environment(
        physics,
        task,
        time_limit=params.episode_s if time_limit is None else time_limit,
        control_timestep=params.control_period,
        **(environment_kwargs or {}),
    )


def _params(task: Task, **fields) -> CableParams:
    try:
        return task.params(**fields)
    except TypeError as err:
        raise CableMJError(f"bad cable task option: {err}") from None


def _fixed_team_factory(n_robots: int, task: Task):
    def factory(
        targets=None, time_limit=None, random=None, environment_kwargs=None, observations="paper", **param_fields
    ):
        fixed = {"n_robots", "robot_positions"} & param_fields.keys()
        if fixed:
            raise CableMJError(
                f"domain 'cable{n_robots}' has {n_robots} robots; use domain 'cable' to set {', '.join(sorted(fixed))}"
            )
        return make_environment(
            _params(task, n_robots=n_robots, **param_fields),
            targets,
            time_limit,
            random,
            environment_kwargs,
            task,
            observations,
        )

    factory.__doc__ = f"The paper's regular {n_robots}-robot team, {task.name}: {task.summary}."
    return factory


def _any_team_factory(task: Task):
    def factory(
        n_robots=3,
        robot_positions=None,
        targets=None,
        time_limit=None,
        random=None,
        environment_kwargs=None,
        observations="paper",
        **param_fields,
    ):
        params = _params(task, n_robots=n_robots, robot_positions=robot_positions, **param_fields)
        return make_environment(params, targets, time_limit, random, environment_kwargs, task, observations)

    factory.__doc__ = (
        f"Any team (``n_robots`` on a regular polygon, or ``robot_positions``), {task.name}: {task.summary}."
    )
    return factory


def _domain(make, tags: tuple[str, ...]) -> containers.TaggedTasks:
    """One suite task per task of :data:`~cable_mj.envs.tasks.TASKS`, named as the task."""
    domain = containers.TaggedTasks()
    for task in TASKS.values():
        factory = make(task)
        factory.__name__ = factory.__qualname__ = task.name
        domain.add(*tags)(factory)
    return domain


#: domain name -> its tasks, in the shape of ``dm_control.suite``'s per-module ``SUITE``. The
#: paper's teams are the benchmark: every level of the ladder at N = 3 and N = 5.
DOMAINS = {
    "cable": _domain(_any_team_factory, ()),
    "cable3": _domain(lambda task: _fixed_team_factory(3, task), ("benchmarking",)),
    "cable5": _domain(lambda task: _fixed_team_factory(5, task), ("benchmarking",)),
}
