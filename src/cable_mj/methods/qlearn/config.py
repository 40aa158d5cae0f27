"""What a Q-learning run is set to do (:class:`QConfig`), in a module without numba or torch, so
the command line checks every setting, and every path, before the training's heavy imports."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from cable_mj.envs.observations import FRAMES, check_frame
from cable_mj.envs.tasks import TASKS, get_task
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import git_commit
from cable_mj.methods.training import TrainingRun
from cable_mj.physics.params import CableParams

VARIANTS = ("plain", "hysteretic")


@dataclasses.dataclass(frozen=True)
class QConfig:
    """Every training choice, with the reason for its default."""

    #: The task whose standard train episodes the robots learn on (cable_mj.envs.tasks).
    task: str = dataclasses.field(default="reach", metadata={"choices": tuple(TASKS)})
    #: Training scenarios: the task's standard train episodes (targets and the task's draws of
    #: physics, delay and noise); the seed paper used 50 targets for 5 robots.
    scenarios: int = 50
    #: Episodes in all; episode e runs training target e mod ``scenarios``. ``for_team`` gives
    #: 5000 for 3 robots and 20000 for more.
    episodes: int = 5000
    #: Episodes simulated side by side on the twin (one batch row each).
    batch: int = 100
    #: Seed of the exploration and of the network fits.
    seed: int = 0
    #: "plain" is Eqn 4; "hysteretic" (Matignon et al. 2007) learns from bad news at ``beta``
    #: only, so a robot does not blame its own action for a teammate's exploration.
    variant: str = dataclasses.field(default="plain", metadata={"choices": VARIANTS})
    #: Eqn 4 learning rate. Constant: rewards are noisy (the object rings at ~30 Hz), a small
    #: constant rate averages that noise over ~1/alpha visits and keeps tracking the teammates
    #: (0.05 left the greedy action flipping between neighbouring levels).
    alpha: float = 0.01
    #: Hysteretic rate for negative TD errors (Matignon et al. use alpha / 10).
    beta: float = 0.001
    #: Discount per 20 ms control step. With Eqn 3 the return telescopes into "distance now minus
    #: discounted future distance", so gamma sets the horizon: 0.8 looks ~0.1 s ahead, which
    #: sees an overshoot (the motors stop within a step) while the bootstrapped noise of far
    #: states stays small (0.95 gave noisier tables and worse networks).
    gamma: float = 0.8
    #: Reward of the transition in which a cable breaks (m of progress): larger than any
    #: progress an episode can make (< 0.5 m), so no state-action pays for a break.
    break_penalty: float = 1.0
    #: Exploration: epsilon falls linearly from start to end over the first ``eps_decay`` of the
    #: episodes, then stays at the end value so every table keeps adapting to its teammates.
    eps_start: float = 0.5
    #: Exploration rate after the decay.
    eps_end: float = 0.05
    #: Share of the episodes over which epsilon decays.
    eps_decay: float = 0.7
    #: Behaviour only: a robot's level may move at most this many steps per control period
    #: (None: no limit). Q-learning is off-policy, so the update is still Eqn 4 on the level
    #: actually applied. Without it the greedy tables' jumps between -12 and +12 V ring the
    #: 3-robot object (27 Hz, just above the 25 Hz Nyquist rate of the 50 Hz control) at m/s,
    #: and the tables learn that noise (N=3 test successes without it, 20000 episodes: table
    #: 4/100, network 3/100; with 1, 5000 episodes: 96 and 100).
    slew: int | None = 1
    #: Velocity axes the robots see: "robot" (radial, tangential) lines bin edges up with the
    #: one direction the robot's own cable pulls; "world" is the paper's (x, y).
    frame: str = dataclasses.field(default="robot", metadata={"choices": FRAMES})
    #: Bin edges of |rho| in m, mirrored about 0: fine near 0 because success needs 2 cm.
    rho_edges_m: tuple[float, ...] = (0.003, 0.008, 0.015, 0.03, 0.06, 0.12, 0.25)
    #: Bin edges of |phi| in rad, mirrored: 3 bins (~4 cm sideways at 0.5 m). A robot's cable
    #: moves the object toward itself, so the side matters little; 7 bins only thinned the data.
    phi_edges_rad: tuple[float, ...] = (0.08,)
    #: Bin edges of |v| in m/s (each component), mirrored: 3 bins. Sampled at 50 Hz, the
    #: velocity mostly shows the object's 27-35 Hz ringing (cm/s even when it sits on target),
    #: so finer bins (1 and 5 cm/s) put almost every visit in the outer bins.
    vel_edges_ms: tuple[float, ...] = (0.1,)
    #: Voltage levels as offsets from the hold voltage (clipped to +-max_voltage): dense near
    #: 0, where an offset of 1 V moves the reel 8 mm/s, plus full speed either way.
    volt_offsets: tuple[float, ...] = (-14.0, -6.0, -2.5, -1.0, 0.0, 1.0, 2.5, 6.0, 14.0)
    #: Distillation: a state enters the dataset once it was visited this many times; rarer
    #: states have noisy greedy actions that pulled the fitted network toward 0 V (N=5 network,
    #: before the slew limit: 50 visits 67/100, 500 visits 93/100).
    min_visits: int = 500
    #: The network: 30 tanh hidden units (paper), full-batch Adam on MSE of volts / V_max.
    hidden: int = 30
    #: Adam's learning rate.
    lr: float = 0.01
    #: Early stopping: keep the weights with the lowest error on a held-out ``val_fraction`` of
    #: the states, stop after ``patience`` epochs without improvement. The loss plateaus for a
    #: few hundred epochs before the steps in rho are fitted, so 200 stopped too early.
    max_epochs: int = 5000
    #: Epochs without improvement before the fit stops.
    patience: int = 500
    #: Share of the states held out to pick the weights.
    val_fraction: float = 0.2
    #: Checkpoint after this many batches.
    checkpoint_every: int = 5
    #: Reward weight of the share of the episode outside the 2 cm radius (cable_mj.methods.objective).
    #: 0 is the paper's reward and the default: with the GA's weight of 2 the shipped recipe
    #: learns far less (validation 0/20 at N = 3 and 8/20 at N = 5 against 20/20 with 0; see the
    #: README), because every period away from the target now costs the same however it moves.
    outside_weight: float = 0.0
    #: Validation episodes (the task's standard validation split), scored by the greedy tables
    #: at every point of the learning curve.
    validation: int = 20
    #: Episodes between points of the learning curve.
    curve_every: int = 1000

    def __post_init__(self) -> None:
        get_task(self.task)
        if self.variant not in VARIANTS:
            raise CableMJError(f"unknown Q-learning variant {self.variant!r}; expected one of {VARIANTS}")
        check_frame(self.frame)
        for name in (
            "scenarios",
            "episodes",
            "batch",
            "seed",
            "min_visits",
            "hidden",
            "max_epochs",
            "patience",
            "checkpoint_every",
            "slew",
            "validation",
            "curve_every",
        ):
            value = getattr(self, name)
            if name == "slew" and value is None:
                continue
            if not isinstance(value, int) or isinstance(value, bool) or value < (0 if name == "seed" else 1):
                raise CableMJError(
                    f"Q-learning setting {name} must be an integer >= {0 if name == 'seed' else 1}, got {value!r}"
                )
        for name in (
            "alpha",
            "beta",
            "gamma",
            "break_penalty",
            "eps_start",
            "eps_end",
            "eps_decay",
            "lr",
            "val_fraction",
            "outside_weight",
        ):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise CableMJError(f"Q-learning setting {name} must be a finite number, got {value!r}")
        if not (0 < self.alpha <= 1 and 0 < self.beta <= 1 and 0 <= self.gamma < 1):
            raise CableMJError("need 0 < alpha, beta <= 1 and 0 <= gamma < 1")
        if not (0 <= self.eps_end <= 1 and 0 <= self.eps_start <= 1 and 0 < self.eps_decay <= 1):
            raise CableMJError("need eps_start, eps_end in [0, 1] and eps_decay in (0, 1]")
        if not (self.lr > 0 and 0 < self.val_fraction < 1 and self.break_penalty >= 0 and self.outside_weight >= 0):
            raise CableMJError("need lr > 0, 0 < val_fraction < 1, break_penalty >= 0 and outside_weight >= 0")
        for name in ("rho_edges_m", "phi_edges_rad", "vel_edges_ms", "volt_offsets"):
            values = np.asarray(getattr(self, name), dtype=object)
            if (
                values.ndim != 1
                or len(values) == 0
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values)
            ):
                raise CableMJError(f"Q-learning setting {name} must be a non-empty list of finite numbers")
            if name != "volt_offsets" and not (values[0] > 0 and np.all(np.diff(values.astype(float)) > 0)):
                raise CableMJError(f"Q-learning setting {name} must be positive and increasing, got {list(values)}")
        if len(self.volt_offsets) > 127:
            raise CableMJError("at most 127 voltage levels (greedy tables store int8 actions)")

    @classmethod
    def for_team(cls, n_robots: int, **settings) -> QConfig:
        """The defaults for a team of ``n_robots``: 5000 episodes for 3 robots, 20000 for more:
        each robot moves the object by ~1/N of its reel, so a larger team's rewards carry less
        of its own action (the paper also trained 5 robots longer)."""
        return cls(**{"episodes": 5000 if n_robots <= 3 else 20000, **settings})

    def to_dict(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))


# -- the trainer (cable-mj train qlearn, the sweep) --------------------------------------------------
class QTrainer:
    """Independent Q-learners and their distillation as a :class:`cable_mj.methods.training.Trainer`."""

    name = "qlearn"
    help = "independent Q-learners distilled into networks (paper §4.2)"
    config_class = QConfig
    skip = ()
    budgets = {
        "tiny": {"episodes": 20, "batch": 10, "min_visits": 1, "max_epochs": 50},
        "laptop": {},
    }  # its defaults: about 1 and 4 minutes

    def config(self, settings: dict, physics: dict) -> QConfig:
        settings = dict(settings)  # the team size is the physics' (params), not a field
        return QConfig.for_team(settings.pop("robots", 3), **settings)

    def method(self, cfg: QConfig) -> str:
        return "qlearn"

    def train(
        self, cfg: QConfig, params: CableParams, *, checkpoint, resume: bool, progress: bool, command: str | None
    ) -> TrainingRun:
        from cable_mj.methods.qlearn import learner  # numba/torch: only when it trains

        tables = learner.train(params, cfg, checkpoint=checkpoint, resume=resume, progress=progress)
        weights, reports = learner.distil(cfg, params, tables)
        curve = [
            {"env_steps": int(e * params.n_control_steps), "wall_s": None, "success": float(ok) / cfg.validation}
            for e, ok in zip(learner.curve_points(cfg, tables.episode), tables.curve["validation_successes"])
        ]
        summary = (
            f"qlearn N={params.n_robots}: {tables.episode} episodes, {tables.wall_s:.0f} s training, "
            f"dataset sizes {[r['samples'] for r in reports]}"
        )
        return TrainingRun(
            summary,
            cfg.to_dict(),
            tables.episode * params.n_control_steps,
            tables.wall_s,
            tables.cpu_s,
            curve,
            git_commit(),
            lambda out: learner.save_run(out, cfg, params, tables, weights, reports, command=command),
        )


TRAINER = QTrainer()
