"""What a student run is set to do (:class:`StudentConfig`), in a module without torch, so the
command line checks every setting before the training's heavy imports."""

from __future__ import annotations

import dataclasses
import json

from cable_mj.envs.tasks import get_task
from cable_mj.errors import CableMJError
from cable_mj.methods.training import TrainingRun, check_network_config, validated_run
from cable_mj.physics.params import CableParams

#: Counters of a run: whole numbers >= 1.
COUNTS = ("iterations", "episodes", "epochs", "minibatch_size", "max_samples", "val_targets", "torch_threads")
#: Largest counter: far beyond any run here, small enough that a typo cannot fill the memory.
MAX_COUNT = 10**9
#: Each real-valued field's range, both ends included.
SHARES = ("teacher_share", "teacher_decay", "keep_share", "command_noise", "average_decay")
MAX_LAYERS, MAX_WIDTH = 8, 2048


@dataclasses.dataclass(frozen=True)
class StudentConfig:
    """Every training choice, with the reason for its default (each ``#:`` comment is its
    ``--help`` text: ``cable-mj train student --help``)."""

    #: team sizes trained on; the robot-frame memory does not depend on N, so one network serves any team
    robots: tuple[int, ...] = (3, 5)
    #: the task whose episodes the training draws: reach-random spans every level of the ladder
    task: str = "reach-random"
    #: seeds torch, the episodes' targets and draws, and which episodes the teacher drives
    seed: int = 0
    #: iterations of collect, aggregate, fit, validate; the saved network is the best on validation (the
    #: validation curve is not monotone: one fit can hold worse than the one before)
    iterations: int = 6
    #: training episodes per team size per iteration (20 s each)
    episodes: int = 256
    #: share of the episodes the teacher drives after the first iteration (the first: all), the rest the
    #: student (DAgger's beta). 1: the teacher drives all, just off its plan by the command noise (DART).
    #: Below 1 the student learns from labels that depend on the other robots' reels, which it cannot see
    teacher_share: float = 1.0
    #: factor on that share per further iteration (1: the same share throughout)
    teacher_decay: float = 1.0
    #: standard deviation of the noise on the teacher's commands where it drives, in units of the voltage
    #: limit (DART, Laskey et al. 2017): it leads the teacher just off its plan, where its labels show
    #: how to get back
    command_noise: float = 0.03
    #: share of the robot-periods kept in the data set (neighbouring periods say nearly the same)
    keep_share: float = 0.1
    #: the data set's size; the oldest samples go first (85 float32 numbers each: 0.5 GB)
    max_samples: int = 1_500_000
    #: the teacher brings a reel that is off its plan back onto it in this time, s (the oracle's own law:
    #: within a 20 ms period, a command that jumps to the voltage limit a millimetre off the plan, which
    #: no regression can follow off the plan)
    catch_up_s: float = 0.1
    #: the network collected with, validated and saved is a running average of the fitted weights, moved
    #: towards them by 1 - this per gradient step (0: the fitted weights themselves): a fit's last steps
    #: shake the hold by the centimetre a strict success turns on, the average much less
    average_decay: float = 0.999
    #: passes over the data set per iteration
    epochs: int = 3
    #: samples per gradient step
    minibatch_size: int = 2048
    #: Adam's step size, annealed linearly over the iterations
    lr: float = 1e-3
    #: tanh hidden layers
    hidden: tuple[int, ...] = (128, 128)
    #: validation episodes per team size (the task's standard validation draws); the saved network is
    #: the best on them
    val_targets: int = 50
    #: torch CPU threads
    torch_threads: int = 2

    def __post_init__(self) -> None:
        check_network_config(self, COUNTS, MAX_COUNT, MAX_LAYERS, MAX_WIDTH)
        get_task(self.task)
        for name in SHARES:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not 0.0 <= value <= 1.0:
                raise CableMJError(f"{name} must lie in [0, 1], got {value!r}")
        if not (
            isinstance(self.catch_up_s, (int, float))
            and not isinstance(self.catch_up_s, bool)
            and 0.0 < self.catch_up_s <= 10.0
        ):
            raise CableMJError(f"catch_up_s must lie in (0, 10], got {self.catch_up_s!r}")
        if not (isinstance(self.lr, (int, float)) and not isinstance(self.lr, bool) and 0.0 < self.lr <= 1.0):
            raise CableMJError(f"lr must lie in (0, 1], got {self.lr!r}")
        if get_task(self.task).paths:
            raise CableMJError(f"the student learns to reach; task {self.task!r} moves its target")

    def params(self, n_robots: int) -> CableParams:
        """The nominal system of a team of ``n_robots`` on the task (its draws vary per episode)."""
        return get_task(self.task).params(n_robots=n_robots)

    def to_dict(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))


# -- the trainer (cable-mj train student, the sweep) -------------------------------------------------
class StudentTrainer:
    """Imitation of the oracle (DART, optionally DAgger) as a :class:`cable_mj.methods.training.Trainer`."""

    name = "student"
    help = "a per-robot network on its own memory, distilled from the oracle on the batched twin"
    config_class = StudentConfig
    skip: tuple[str, ...] = ()
    budgets = {
        "tiny": {"iterations": 1, "episodes": 2, "val_targets": 2, "keep_share": 0.05},
        "laptop": {},
    }

    def config(self, settings: dict, physics: dict) -> StudentConfig:
        if physics:
            raise CableMJError("the student trains on its task's physics; --set is not taken")
        robots = settings.get("robots", StudentConfig.robots)
        return StudentConfig(**{**settings, "robots": (robots,) if isinstance(robots, int) else tuple(robots)})

    def method(self, cfg: StudentConfig) -> str:
        return "student"

    def train(
        self, cfg: StudentConfig, params: CableParams, *, checkpoint, resume: bool, progress: bool, command: str | None
    ) -> TrainingRun:
        from cable_mj.methods.student import imitation  # torch: only when it trains

        if resume:
            raise CableMJError("a student run does not checkpoint (it lasts minutes); rerun it")
        run = imitation.train(cfg, progress=progress)
        return validated_run(
            "student",
            cfg,
            run,
            f"iteration {run.best['iteration']}",
            lambda out: imitation.save_run(out, cfg, run, command),
        )


TRAINER = StudentTrainer()
