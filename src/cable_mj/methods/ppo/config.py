"""What a PPO run is set to do (:class:`PPOConfig`), in a module without torch, so the command
line checks every setting, and every path, before the training's heavy imports."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from cable_mj.envs.observations import EPISODE_PHYSICS, check_observations, input_count
from cable_mj.envs.tasks import get_task
from cable_mj.errors import CableMJError
from cable_mj.methods.memory import OBSERVATIONS as HISTORY_OBSERVATIONS
from cable_mj.methods.memory import feature_count
from cable_mj.methods.training import TrainingRun, check_network_config, validated_run
from cable_mj.physics.params import CableParams

#: Counters of a run: whole numbers >= 1.
COUNTS = (
    "total_env_steps",
    "num_envs",
    "num_steps",
    "update_epochs",
    "minibatch_size",
    "eval_every",
    "val_targets",
    "checkpoint_every",
    "torch_threads",
)
#: Largest counter: 10^12 env-steps is ~10^5 times the shipped runs.
MAX_COUNT = 10**12
#: What a robot's network may remember: nothing (its present inputs), or the ``history`` of
#: :mod:`cable_mj.methods.memory` (its own last observations and commands, a clock, its motor's fit).
MEMORIES = ("none", "history")
#: What each robot's critic reads (training only: the actor, the deployed network, reads its own inputs
#: whatever this is): its actor's inputs (IPPO), or those and its episode's physics as drawn
#: (``privileged``: :meth:`cable_mj.envs.batch.BatchEnv.episode_physics`).
CRITICS = ("own", "privileged")
#: Numbers the privileged critic reads besides its actor's: the episode's physics.
PRIVILEGED_INPUTS = len(EPISODE_PHYSICS)
#: The network's shape: enough for any policy on four inputs, bounded so a typo cannot fill the memory.
MAX_LAYERS, MAX_WIDTH = 16, 4096
#: Each real-valued field's range: (low, high, (low included, high included)).
RANGES = {
    "gamma": (0.0, 1.0, (True, False)),
    "gae_lambda": (0.0, 1.0, (True, True)),
    "lr": (0.0, 1.0, (False, True)),
    "clip_coef": (0.0, 10.0, (False, True)),
    "vf_coef": (0.0, 1e6, (True, True)),
    "ent_coef": (0.0, 1e6, (True, True)),
    "max_grad_norm": (0.0, 1e6, (False, True)),
    "init_log_std": (-20.0, 2.0, (True, True)),
    "reward_scale": (0.0, 1e6, (False, True)),
    "smooth_coef": (0.0, 1e6, (True, True)),
    "break_penalty": (0.0, 1e6, (True, True)),
}
#: Rollout buffers, float32, per number an agent-period keeps past its observation's: action,
#: log-probability, value, reward; all of it three times (the flattened batch's copies).
BUFFERED_PER_AGENT_PERIOD = 4
MAX_BUFFER_BYTES = 4 * 2**30


def check_memory(memory, observations: str) -> str:
    """``memory`` if it is one of :data:`MEMORIES` and readable from ``observations``, else a one-line
    error (a config's setting, or a file's)."""
    if memory not in MEMORIES:
        raise CableMJError(f"memory must be one of {', '.join(MEMORIES)}, got {memory!r}")
    if memory == "history" and observations != HISTORY_OBSERVATIONS:
        raise CableMJError(
            f"memory history reads the {HISTORY_OBSERVATIONS} observations: add --observations {HISTORY_OBSERVATIONS}"
        )
    return memory


def _number(value) -> bool:
    return (
        isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, bool)
        and math.isfinite(value)
    )


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Every training choice, with the reason for its default (each ``#:`` comment is its
    ``--help`` text: ``cable-mj train ppo --help``)."""

    #: team sizes trained on, one vector env each; several sizes make one controller for any team
    #: (robot-frame inputs do not depend on N)
    robots: tuple[int, ...] = (3,)
    #: the task (cable_mj.envs.tasks) whose episodes the training draws
    task: str = "reach"
    #: what each robot's network reads: "paper" (the four inputs) or "proprio" (also its own reel,
    #: reel speed and motor current); recorded in the file, so it is handed that set when it runs
    observations: str = "paper"
    #: what each robot's network remembers: "none" (its present inputs) or "history" (its own last 10
    #: observations and commands, a clock and a fit of its own motor, as the student's; needs proprio)
    memory: str = "none"
    #: what each robot's critic reads (training only; the deployed actor reads its own inputs either way):
    #: "own" (IPPO: the actor's inputs) or "privileged" (also its episode's mass, motor speed, cable
    #: stiffness, delay and noise as drawn: an asymmetric actor-critic, MAPPO's centralised critic in a
    #: form that serves every team size), so the returns of a light object on fast motors and of a heavy
    #: one on slow motors are not one blurred estimate
    critic: str = "own"
    #: seeds torch, the env's targets and the task's draws
    seed: int = 0
    #: team control periods in all (every env of every team size counts one per step), 6k 20 s episodes:
    #: N = 3 holds all 50 validation targets from ~1.6M on, the rest lowers the Eqn 2 cost
    total_env_steps: int = 6_000_000
    #: teams stepped side by side per team size: 256 x 64 steps gives 16k periods per update; more makes
    #: each update slower without better gradients here
    num_envs: int = 256
    #: rollout length per update (1.3 s of a 20 s episode); episodes are staggered at the start so every
    #: rollout sees every phase of an episode
    num_steps: int = 64
    #: discount per 20 ms period: a 2 s horizon, long enough to see an arrival coming, short enough that
    #: the critic's targets stay low-variance
    gamma: float = 0.99
    #: GAE's bias-variance trade-off (CleanRL's default)
    gae_lambda: float = 0.95
    #: Adam step size, annealed linearly to 0 (CleanRL's default)
    lr: float = 3e-4
    #: passes over each rollout (CleanRL's default). 1 is the quick recipe (with 3 M env-steps): at N = 5
    #: it held the 50 validation targets at 1.9-2.1 M env-steps, not 1.6-1.7 M, in 0.4x the CPU time,
    #: as the update is most of a run and the twin's steps are cheap (benchmarks/README.md)
    update_epochs: int = 4
    #: agent-periods per gradient step: ~20-100 steps per epoch at 256 envs
    minibatch_size: int = 4096
    #: PPO's ratio clip (CleanRL's default)
    clip_coef: float = 0.2
    #: value-loss weight (CleanRL's default)
    vf_coef: float = 0.5
    #: entropy bonus: none, the learned std shrinks on its own (CleanRL's default)
    ent_coef: float = 0.0
    #: gradient clipping (CleanRL's default)
    max_grad_norm: float = 0.5
    #: tanh hidden layers of actor and critic: 4.5k weights, enough for a smooth 4-input law, cheap to
    #: run in numpy at deployment
    hidden: tuple[int, ...] = (64, 64)
    #: initial exploration, std of the command in units of the voltage limit: e^-2 x 12 V = 1.6 V;
    #: larger jumps ring the undamped object
    init_log_std: float = -2.0
    #: Eqn 3 progress in cm, so returns are O(1-10) for the critic
    reward_scale: float = 100.0
    #: weight of the actor's smoothness loss, the mean |mu(o_t+1) - mu(o_t)| in units of the voltage
    #: limit. Without it the N = 5 network chattered (mean |dV| 2.0 V, ripple 3.5 V at rest); as a
    #: reward term instead (effort per sampled command) it taxed exploration and the policy froze
    smooth_coef: float = 1.0
    #: reward of the period a cable breaks (cm): more than any episode's progress (< 50 cm), so no
    #: policy pays for a break
    break_penalty: float = 100.0
    #: updates between validation evaluations (the learning curve's points)
    eval_every: int = 10
    #: validation targets per team size (and task of validate_on); the saved network is the best on them
    #: (strict successes, then Eqn 2 cost), not the last
    val_targets: int = 50
    #: the tasks whose validation episodes pick the saved network (none given: the training task). A
    #: network for every ladder level is picked on every level's episodes: the paper's slow motors sit at
    #: the corner of reach-random's motor range, where its own validation draws few episodes
    validate_on: tuple[str, ...] = ()
    #: updates between checkpoints
    checkpoint_every: int = 20
    #: torch CPU threads: one, the machine is shared and the networks are small
    torch_threads: int = 1
    #: physical parameters changed from the task's (``--set KEY=VALUE``), as (name, value) pairs; every
    #: training env and validation episode runs this system
    physics: tuple[tuple[str, object], ...] = ()

    def __post_init__(self) -> None:
        check_network_config(self, COUNTS, MAX_COUNT, MAX_LAYERS, MAX_WIDTH)
        check_memory(self.memory, check_observations(self.observations))
        if self.critic not in CRITICS:
            raise CableMJError(f"critic must be one of {', '.join(CRITICS)}, got {self.critic!r}")
        try:
            physics = dict(self.physics)
        except (TypeError, ValueError):
            raise CableMJError(f"physics must be (name, value) pairs, got {self.physics!r}") from None
        object.__setattr__(self, "physics", tuple(physics.items()))
        get_task(self.task)
        for name, (low, high, closed) in RANGES.items():
            value = getattr(self, name)
            if (
                not _number(value)
                or not (low <= value <= high)
                or (value == low and not closed[0])
                or (value == high and not closed[1])
            ):
                raise CableMJError(
                    f"{name} must lie in {'[('[not closed[0]]}{low:g}, {high:g}{'])'[not closed[1]]}, got {value!r}"
                )
        per_agent_period = 4 * (self.inputs + self.critic_extra + BUFFERED_PER_AGENT_PERIOD) * 3
        buffer_bytes = per_agent_period * self.num_steps * self.num_envs * sum(self.robots)
        if buffer_bytes > MAX_BUFFER_BYTES:
            raise CableMJError(
                f"num_envs {self.num_envs} x num_steps {self.num_steps} x robots {self.robots} needs "
                f"{buffer_bytes / 2**30:.1f} GiB of rollout buffers; at most "
                f"{MAX_BUFFER_BYTES / 2**30:.0f} GiB"
            )
        if "robot_positions" in dict(self.physics) or "n_robots" in dict(self.physics):
            raise CableMJError("physics: give the team sizes with robots (one network serves every layout of them)")
        object.__setattr__(self, "validate_on", tuple(self.validate_on))
        names = self.validate_on
        if not all(isinstance(name, str) for name in names) or len(set(names)) < len(names):
            raise CableMJError(f"validate_on must name distinct tasks, got {self.validate_on!r}")
        for name in dict.fromkeys((self.task, *self.validation_tasks)):
            for n in self.robots:
                self.params(n, name)  # a bad override is a one-line error here, not in the first env

    @property
    def validation_tasks(self) -> tuple[str, ...]:
        """The tasks whose validation episodes pick the saved network."""
        return self.validate_on or (self.task,)

    def params(self, n_robots: int, task: str | None = None) -> CableParams:
        """The system a team of ``n_robots`` trains on (or validates on, for a ``task`` of
        ``validate_on``): the task's, with ``physics``."""
        chosen = get_task(task or self.task)
        fixed = sorted(set(dict(self.physics)) & set(dict(chosen.overrides)))
        if fixed:
            raise CableMJError(f"physics: task {chosen.name!r} fixes {', '.join(fixed)}")
        try:
            return chosen.params(n_robots=n_robots, **dict(self.physics))
        except TypeError as err:  # a name CableParams does not have
            raise CableMJError(f"physics: {err}") from None

    @property
    def inputs(self) -> int:
        """Numbers a robot's network reads: its observation set's, or its memory's."""
        return feature_count() if self.memory == "history" else input_count(self.observations)

    @property
    def critic_extra(self) -> int:
        """Numbers a robot's critic reads besides its actor's inputs."""
        return PRIVILEGED_INPUTS if self.critic == "privileged" else 0

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.num_steps * len(self.robots)

    @property
    def num_updates(self) -> int:
        return max(1, self.total_env_steps // self.steps_per_update)

    def to_dict(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))


# -- the trainer (cable-mj train ppo, the sweep) -----------------------------------------------------
class PPOTrainer:
    """IPPO as a :class:`cable_mj.methods.training.Trainer`."""

    name = "ppo"
    help = "IPPO: one network shared by every robot, trained by PPO on the batched twin"
    config_class = PPOConfig
    skip = ("physics",)  # given with --set
    budgets = {
        "tiny": {
            "total_env_steps": 192,
            "num_envs": 8,
            "num_steps": 8,
            "minibatch_size": 64,
            "eval_every": 2,
            "val_targets": 2,
        },
        "laptop": {"total_env_steps": 2_000_000},
    }  # the shipped runs held validation from 1.7-1.9 M

    def config(self, settings: dict, physics: dict) -> PPOConfig:
        robots = settings.get("robots", (3,))
        return PPOConfig(
            **{**settings, "robots": (robots,) if isinstance(robots, int) else tuple(robots)},
            physics=tuple(physics.items()),
        )

    def method(self, cfg: PPOConfig) -> str:
        if cfg.memory == "history":
            return "ppo-memory"
        return "ppo-shared" if len(cfg.robots) > 1 else "ppo"

    def train(
        self, cfg: PPOConfig, params: CableParams, *, checkpoint, resume: bool, progress: bool, command: str | None
    ) -> TrainingRun:
        from cable_mj.methods.ppo import learner  # numba/torch: only when it trains

        run, _ = learner.train(cfg, checkpoint=checkpoint, resume=resume, progress=progress)
        return validated_run(
            "ppo", cfg, run, f"update {run.best['update']}", lambda out: learner.save_run(out, cfg, run, command)
        )


TRAINER = PPOTrainer()
