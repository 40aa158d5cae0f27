"""Gymnasium interfaces on the batched environment: one team as an ``Env``, B teams as a
``VectorEnv`` at the twin's full speed, registered on ``import cable_mj``::

    env = gymnasium.make("cable_mj/Reach5-v0", render_mode="rgb_array")
    envs = gymnasium.make_vec("cable_mj/Reach5-v0", num_envs=4096, vectorization_mode="vector_entry_point")

Ids (:mod:`cable_mj.envs.registration`): one per task and team, ``cable_mj/Reach3-v0``,
``cable_mj/Reach5-v0`` and ``cable_mj/Reach-v0`` (any team: ``n_robots=7`` or
``robot_positions=[[x, y], ...]``) for the paper's task, likewise for every task of
:data:`cable_mj.envs.tasks.TASKS`, whose draws (physics, delay, noise) each episode gets. Every
constructor takes ``task``, ``frame`` ("world": the paper's inputs, "robot": robot-frame velocities),
``backend`` ("twin" or "mujoco"), ``targets`` (a list of [x, y] cycled per episode; default:
drawn uniformly from the task's target region, seeded by ``reset(seed=...)``), ``reward_scale``
(the reward's multiplier, default 1; :func:`unit_reward_scale` gives rewards of order 1), ``fault``
(a standard mid-episode perturbation of :data:`cable_mj.envs.perturbations.PERTURBATIONS`, drawn per
episode from the env's generator: which robot, when, how much), ``observations`` (the observation
set: "paper", or "proprio" with each robot's own reel and motor current) and any
:class:`~cable_mj.physics.params.CableParams` field (``stiffness=80.0``); an unknown keyword raises
:class:`~cable_mj.errors.CableMJOptionError`, a ``TypeError`` as Python's own.

Observations are every robot's scaled inputs, (N, 4) per team (row i is robot i's own; (N, 7) for "proprio"),
actions the N voltages, reward the team's Eqn 3 progress per control step. A broken cable
terminates; the end of the 20 s episode truncates. The vector env autoresets in Gymnasium's
default ``next-step`` mode (``metadata["autoreset_mode"]``; ``autoreset_mode=`` chooses
"SameStep" or "Disabled"), takes ``reset(options={"reset_mask": m})``, and reseeds env i with
``seed + i`` so that it steps exactly as a single env reset with that seed (sensor noise, where a
task has it, comes from one generator for the whole batch, seeded by ``seed``: reproducible,
but not the numbers of single envs). At each episode end
``info["episode"]`` holds its return "r", length "l" and the scores (success, arrived, cost,
arrival_s, and rms_error: the tracking error after the task's settle time), with
``info["_episode"]`` marking the envs that ended: the shape Gymnasium's ``RecordEpisodeStatistics``
over a ``SyncVectorEnv`` gives (each key with its "_key" mask, and wall time "t"); in same-step
mode also as ``info["final_info"]`` (with ``info["_final_info"]``), where that pair puts it.
"""

from __future__ import annotations

import time

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from cable_mj.envs.batch import BatchEnv, check_seed
from cable_mj.envs.observations import check_observations, input_count
from cable_mj.envs.perturbations import Faults, get_perturbation
from cable_mj.envs.target_sets import check_targets
from cable_mj.envs.tasks import Task, get_task
from cable_mj.errors import CableMJError, CableMJOptionError
from cable_mj.physics.params import CableParams


def team_params(task: Task, n_robots: int = 3, robot_positions=None, **param_fields) -> CableParams:
    """The team's nominal :class:`CableParams` for ``task`` from the constructors' keywords (a
    one-line error for a bad one)."""
    try:
        return task.params(n_robots=n_robots, robot_positions=robot_positions, **param_fields)
    except TypeError as err:
        raise CableMJOptionError(f"bad cable environment option: {err}") from None


def check_reward_scale(scale) -> float:
    """``reward_scale`` as a float: a positive finite number (a one-line error otherwise)."""
    if (
        isinstance(scale, bool)
        or not isinstance(scale, (int, float, np.integer, np.floating))
        or not np.isfinite(scale)
        or scale <= 0
    ):
        raise CableMJError(f"reward_scale must be a positive finite number, got {scale!r}")
    return float(scale)


def unit_reward_scale(params: CableParams) -> float:
    """The ``reward_scale`` that makes a step's reward the object's progress as a fraction of the
    cable length a motor reels in one control period at full speed: of order 1 (500 for the
    paper's motors), what RL libraries' default learning rates and value heads expect."""
    return 1.0 / (params.noload_speed * params.control_period)


#: Largest rendered frame side (MuJoCo's offscreen buffers grow to it).
MAX_PIXELS = 8192


class _Teams:
    """B teams on a :class:`BatchEnv`, each with its own episode counter and generator (targets
    and the task's draws of env i come from generator i)."""

    def __init__(
        self,
        num_envs: int,
        frame: str,
        backend: str,
        targets,
        params: CableParams,
        task: Task,
        reward_scale: float = 1.0,
        fault: str | None = None,
        observations: str = "paper",
    ):
        self.params, self.task = params, task
        self.fault = None if fault is None else get_perturbation(fault)
        self.reward_scale = check_reward_scale(reward_scale)
        if task.paths and targets is not None:
            raise CableMJError(f"task {task.name!r} moves its targets along drawn paths; it takes no targets")
        self.batch = BatchEnv(
            params, num_envs, backend=backend, frame=frame, track_from_s=task.settle_s, observations=observations
        )
        self.targets = None if targets is None else check_targets(params, targets)
        self.rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self.episode = np.zeros(num_envs, dtype=np.int64)
        self.returns = np.zeros(num_envs)
        self.started = np.zeros(num_envs)  # perf_counter at each env's reset, for the episode's "t"

    def reset(self, rows: np.ndarray, seed: int | None) -> np.ndarray:
        if seed is not None:
            for i in rows:
                self.rngs[i] = seeding.np_random(int(seed) + int(i))[0]
        if self.task.paths:
            new = None  # the draw's paths give the targets
        elif self.targets is not None:
            new = self.targets[self.episode[rows] % len(self.targets)]
        else:
            new = np.array([self.task.sample_targets(self.params, 1, self.rngs[i])[0] for i in rows]).reshape(-1, 2)
        self.episode[rows] += 1
        self.returns[rows] = 0.0
        self.started[rows] = time.perf_counter()
        mask = np.zeros(self.batch.batch, dtype=bool)
        mask[rows] = True
        faults = (
            None if self.fault is None else Faults.concat([self.fault.draw(self.params, 1, self.rngs[i]) for i in rows])
        )
        if not self.task.varies:
            return self.batch.reset(new, mask=mask, seed=seed, faults=faults)
        draws = [self.task.draw(self.params, 1, self.rngs[i]) for i in rows]
        physics = None if draws[0].physics is None else [d.physics[0] for d in draws]  # type: ignore[index]  # (every draw has physics when the first has)
        delay = None if draws[0].delay is None else np.concatenate([d.delay for d in draws])
        noise = None if draws[0].noise is None else np.concatenate([d.noise for d in draws])
        paths = None if draws[0].paths is None else np.concatenate([d.paths for d in draws])
        return self.batch.reset(
            new, paths=paths, mask=mask, physics=physics, delay=delay, noise=noise, seed=seed, faults=faults
        )

    def step(self, volts) -> tuple:
        obs, reward, done, info = self.batch.step(volts)
        reward *= self.reward_scale
        self.returns += reward
        return obs, reward, info["broken"], info["time_limit"], done

    def episode_info(self, done: np.ndarray) -> dict:
        """``info["episode"]`` for the envs that just ended, shaped as Gymnasium's
        ``RecordEpisodeStatistics`` over a ``SyncVectorEnv`` gives it: return "r", length "l",
        wall time "t", and our scores, each key with its "_key" mask."""
        ep = self.batch.episodes()
        stats = {
            "r": self.returns.copy(),
            "l": self.batch.steps.copy(),
            "t": np.round(time.perf_counter() - self.started, 6),
            "success": ep.success,
            "arrived": ep.arrived,
            "cost": ep.cost,
            "arrival_s": ep.arrival_time,
            "rms_error": ep.rms_error,
        }
        episode = {}
        for key, values in stats.items():
            episode[key], episode[f"_{key}"] = np.where(done, values, np.zeros_like(values)), done.copy()
        return {"episode": episode, "_episode": done.copy()}


class CableEnv(gymnasium.Env):
    """One team (see the module docstring); ``render_mode="rgb_array"`` renders the top camera
    of the MuJoCo model at the current state."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        task: str = "reach",
        n_robots: int = 3,
        robot_positions=None,
        frame: str = "world",
        backend: str = "twin",
        targets=None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera: str = "top",
        reward_scale: float = 1.0,
        fault: str | None = None,
        observations: str = "paper",
        **param_fields,
    ):
        self.observations = check_observations(observations)
        if render_mode not in (None, "rgb_array"):
            raise CableMJError(f"unknown render_mode {render_mode!r}; expected None or 'rgb_array'")
        for name, size in (("width", width), ("height", height)):
            if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or not 1 <= size <= MAX_PIXELS:
                raise CableMJError(f"{name} must be a whole number of pixels in 1..{MAX_PIXELS}, got {size!r}")
        self.task = get_task(task)
        self.params = team_params(self.task, n_robots, robot_positions, **param_fields)
        self._teams = _Teams(1, frame, backend, targets, self.params, self.task, reward_scale, fault, observations)
        n, v = self.params.n_robots, self.params.max_voltage
        self.observation_space = gymnasium.spaces.Box(-1.0, 1.0, (n, input_count(observations)), dtype=np.float64)
        self.action_space = gymnasium.spaces.Box(-v, v, (n,), dtype=np.float64)
        self.render_mode, self._size, self._camera = render_mode, (height, width), camera
        self._renderer = None
        self._ended: bool | None = None  # None before the first reset

    def reset(self, *, seed=None, options=None):
        check_seed(seed)
        super().reset(seed=seed)
        obs = self._teams.reset(np.array([0]), seed)
        self._ended = False
        return obs[0], {}

    def step(self, action):
        if self._ended is None:
            raise CableMJError("step before reset: call reset() first")
        if self._ended:
            raise CableMJError("step after the episode ended (terminated or truncated): call reset() first")
        obs, reward, terminated, truncated, done = self._teams.step(np.asarray(action)[None])
        self._ended = bool(done[0])
        info = (
            {k: v[0] for k, v in self._teams.episode_info(done)["episode"].items() if not k.startswith("_")}
            if done[0]
            else {}
        )
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        from cable_mj.physics.model import render_model

        if self._renderer is None:
            height, width = self._size
            model = render_model(self.params, width, height)
            self._renderer = (mujoco.Renderer(model, height, width), mujoco.MjData(model))
        renderer, data = self._renderer
        state = self._teams.batch.state()
        data.qpos[:] = np.concatenate([state.obj_pos[0], state.reel_pos[0]])
        data.mocap_pos[0, :2] = self._teams.batch.targets[0]
        mujoco.mj_forward(renderer.model, data)
        renderer.update_scene(data, camera=self._camera)
        return renderer.render()

    def state(self) -> np.ndarray:
        """(1, 6 + 3N): the centralised state (:meth:`BatchEnv.central_state`)."""
        return self._teams.batch.central_state()

    def close(self):
        if self._renderer is not None:
            self._renderer[0].close()
            self._renderer = None
        self._teams.batch.close()


class CableVectorEnv(VectorEnv):
    """``num_envs`` teams stepped as one batch (see the module docstring)."""

    def __init__(
        self,
        num_envs: int = 1,
        task: str = "reach",
        n_robots: int = 3,
        robot_positions=None,
        frame: str = "world",
        backend: str = "twin",
        targets=None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        reward_scale: float = 1.0,
        fault: str | None = None,
        observations: str = "paper",
        **param_fields,
    ):
        self.observations = check_observations(observations)
        self.task = get_task(task)
        self.params = team_params(self.task, n_robots, robot_positions, **param_fields)
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
            raise CableMJError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self._teams = _Teams(
            self.num_envs, frame, backend, targets, self.params, self.task, reward_scale, fault, observations
        )
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise CableMJError(
                f"unknown autoreset_mode {autoreset_mode!r}; expected one of {[m.value for m in AutoresetMode]}"
            ) from None
        self.metadata = {"autoreset_mode": self.autoreset_mode}
        n, v = self.params.n_robots, self.params.max_voltage
        self.single_observation_space = gymnasium.spaces.Box(
            -1.0, 1.0, (n, input_count(observations)), dtype=np.float64
        )
        self.single_action_space = gymnasium.spaces.Box(-v, v, (n,), dtype=np.float64)
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._pending = np.zeros(self.num_envs, dtype=bool)  # ended last step: reset on this one (next-step mode)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        mask = (options or {}).get("reset_mask")
        if mask is None:
            mask = np.ones(self.num_envs, dtype=bool)
        mask = np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != bool:
            raise CableMJError(f"reset_mask must be a boolean array of shape ({self.num_envs},)")
        check_seed(seed)
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        obs = self._teams.reset(np.flatnonzero(mask), seed)
        self._pending &= ~mask
        return obs, {"episode_start": mask.copy()}

    def step(self, actions):
        if self.autoreset_mode == AutoresetMode.DISABLED and self._pending.any():
            raise CableMJError(
                f"envs {np.flatnonzero(self._pending).tolist()[:8]} ended; with autoreset_mode "
                "Disabled, reset them (options={'reset_mask': ...}) before the next step"
            )
        obs, reward, terminated, truncated, done = self._teams.step(actions)
        info = self._teams.episode_info(done) if done.any() else {}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._pending.any():
            rows = np.flatnonzero(self._pending)
            obs = self._teams.reset(rows, None)
            reward[rows], terminated[rows], truncated[rows] = 0.0, False, False
            info["episode_start"] = self._pending.copy()
        elif self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            info["final_obs"], info["_final_obs"] = obs.copy(), done.copy()
            info["final_info"] = {"episode": info["episode"], "_episode": info["_episode"]}
            info["_final_info"] = done.copy()
            obs = self._teams.reset(np.flatnonzero(done), None)
            info["episode_start"] = done.copy()
        self._pending = done if self.autoreset_mode != AutoresetMode.SAME_STEP else self._pending
        return obs, reward, terminated, truncated, info

    def state(self) -> np.ndarray:
        """(num_envs, 6 + 3N): the centralised state a critic may see (:meth:`BatchEnv.central_state`)."""
        return self._teams.batch.central_state()

    def episode_physics(self) -> np.ndarray:
        """(num_envs, 5): each env's episode as drawn (:meth:`BatchEnv.episode_physics`), for a critic."""
        return self._teams.batch.episode_physics()

    def briefing(self, rows=None):
        """What every robot knows as the episodes of ``rows`` start (:meth:`BatchEnv.briefing`): a
        stateful policy is briefed with it where ``info["episode_start"]`` (reset, autoreset) is set."""
        return self._teams.batch.briefing(rows)

    def close_extras(self, **kwargs):
        self._teams.batch.close()
