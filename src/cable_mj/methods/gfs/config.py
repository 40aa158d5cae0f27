"""What a GA run is set to do (:class:`GAConfig`), in a module without numba, so the command
line checks every setting, and every path, before the training's heavy imports."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from cable_mj.envs.tasks import TASKS, get_task
from cable_mj.errors import CableMJError
from cable_mj.methods.training import TrainingRun
from cable_mj.physics.params import CableParams


@dataclasses.dataclass(frozen=True)
class GAConfig:
    """Everything that determines a training run (same config and seed, same result)."""

    #: Team size N.
    robots: int = 3
    #: The task whose standard train / validation episodes the GA scores (cable_mj.envs.tasks).
    task: str = dataclasses.field(default="reach", metadata={"choices": tuple(TASKS)})
    #: One FIS broadcast to every robot (robot-frame inputs) instead of one per robot.
    shared: bool = False
    #: Training targets (the standard train split; ``for_team`` gives 20 for N = 3, 12 otherwise).
    scenarios: int = 20
    #: Validation targets, scored by each generation's best for the final pick.
    validation: int = 20
    #: Extra train (and validation) scenarios with one dead motor (robot k mod N).
    dead_motor: int = 0
    #: Extra train (and validation) targets, each on a random layout around the object.
    irregular: int = 0
    #: Shared GFS only: further team sizes trained on, each with the same scenarios as ``robots``
    #: (one system serves every team; the metadata's train_scenarios counts them all).
    more_robots: tuple[int, ...] = ()
    #: Teams per generation.
    population: int = 40
    #: Generations, counting the initial population.
    generations: int = 60
    #: Seed of the run's one random generator.
    seed: int = 0
    #: Best teams copied unchanged into the next generation.
    elite: int = 2
    #: Entrants per tournament (the lowest cost wins).
    tournament: int = 3
    #: Probability that a pair of parents is crossed at all.
    crossover_rate: float = 0.9
    #: Probability that a real gene is mutated in a child.
    mutation_rate: float = 0.08
    #: Probability that a rule gene is mutated in a child.
    rule_mutation_rate: float = 0.03
    #: Share of the initial population that are noisy copies of the knowledge seed.
    seeded_fraction: float = 0.5
    #: Generations between checkpoints.
    checkpoint_every: int = 5
    #: Objective weight of the share of the episode outside the 2 cm radius (cable_mj.methods.objective).
    outside_weight: float = 2.0
    #: Objective cost of an episode that is not a strict success.
    failure_weight: float = 1.0
    #: Objective cost per volt of mean |dV| per control period (an effort term).
    effort_weight: float = 0.05

    def __post_init__(self):
        get_task(self.task)
        for f in dataclasses.fields(self):
            if f.type in ("str", str) or f.name == "more_robots":
                continue
            value, kind = (
                getattr(self, f.name),
                bool if f.type in ("bool", bool) else float if f.type in ("float", float) else int,
            )
            ok = (
                isinstance(value, bool)
                if kind is bool
                else isinstance(value, (int, float))
                and not isinstance(value, bool)
                and math.isfinite(value)
                and (kind is float or float(value).is_integer())
            )
            if not ok:
                raise CableMJError(f"GA setting {f.name} must be a finite {kind.__name__}, got {value!r}")
        if self.robots < 3:
            raise CableMJError(f"robots must be an integer >= 3, got {self.robots}")
        if self.population < self.elite + 2 or self.population < self.tournament:
            raise CableMJError(
                f"population must be at least {max(self.elite + 2, self.tournament)}, got {self.population}"
            )
        for name in ("scenarios", "validation", "generations", "tournament", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise CableMJError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("dead_motor", "irregular", "elite", "seed"):
            if getattr(self, name) < 0:
                raise CableMJError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("crossover_rate", "mutation_rate", "rule_mutation_rate", "seeded_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise CableMJError(f"{name} must lie in [0, 1], got {getattr(self, name)}")
        for name in ("outside_weight", "failure_weight", "effort_weight"):
            if getattr(self, name) < 0:
                raise CableMJError(f"{name} must be >= 0, got {getattr(self, name)}")
        more = self.more_robots
        if not isinstance(more, tuple) or not all(
            isinstance(n, int) and not isinstance(n, bool) and n >= 3 for n in more
        ):
            raise CableMJError(f"more_robots must be team sizes >= 3, got {more!r}")
        if more and (not self.shared or len(set(more) | {self.robots}) != len(more) + 1):
            raise CableMJError("more_robots needs --shared (one system for every team) and sizes other than robots")

    @classmethod
    def for_team(cls, robots: int, **settings) -> GAConfig:
        """The defaults for a team of ``robots``: fewer training targets past N = 3, where each
        episode costs more and 12 targets already cover the workspace's directions."""
        return cls(robots=robots, **{"scenarios": 20 if robots == 3 else 12, **settings})

    @property
    def n_systems(self) -> int:
        """Fuzzy systems per individual: 1 shared, or one per robot."""
        return 1 if self.shared else self.robots

    @property
    def frame(self) -> str:
        """Input frame: robot frame lets one shared system fit every robot."""
        return "robot" if self.shared else "world"

    @property
    def kind(self) -> str:
        return "gfs-shared" if self.shared else "gfs"


# -- the trainer (cable-mj train gfs, the sweep) -----------------------------------------------------
class GATrainer:
    """The GA as a :class:`cable_mj.methods.training.Trainer`."""

    name = "gfs"
    help = "train one genetic fuzzy system per robot, or one shared by all (GA on the twin)"
    config_class = GAConfig
    skip = ()
    budgets = {
        "tiny": {"population": 4, "generations": 2, "scenarios": 2, "validation": 2, "elite": 1, "tournament": 2},
        "laptop": {"generations": 20},
    }

    def config(self, settings: dict, physics: dict) -> GAConfig:
        return GAConfig.for_team(**{"robots": 3, **settings})

    def method(self, cfg: GAConfig) -> str:
        return cfg.kind

    def train(
        self, cfg: GAConfig, params: CableParams, *, checkpoint, resume: bool, progress: bool, command: str | None
    ) -> TrainingRun:
        from cable_mj.methods.gfs import ga  # numba/torch: only when it trains

        genes, state, meta = ga.train(cfg, checkpoint, resume, progress=progress, params=params)
        meta["command"] = command
        per_generation = meta["train_scenarios"] * params.n_control_steps
        used = np.cumsum(
            [cfg.population * per_generation] + [(cfg.population - cfg.elite) * per_generation] * (cfg.generations - 1)
        )
        validation = meta["learning_curve"]["sizes"]["validation"]  # over every team size it trains on
        curve = [
            {"env_steps": int(used[g]), "wall_s": None, "success": float(ok) / validation}
            for g, ok in enumerate(state.curve["validation_successes"])
        ]
        result, seed = meta["result"], meta["result"]["seed"]
        summary = (
            f"{cfg.kind} N={cfg.robots} {cfg.task}: generation {result['picked_generation']}, validation "
            f"{result['validation_successes']} held, mean arrival {result['validation_arrival_s']} s, "
            f"objective {result['validation_objective']} (knowledge seed: {seed['validation_successes']}, "
            f"{seed['validation_arrival_s']} s, {seed['validation_objective']}), "
            f"{meta['training_wall_s']:.0f} s"
        )
        return TrainingRun(
            summary,
            dataclasses.asdict(cfg),
            int(used[-1]),
            meta["training_wall_s"],
            meta["training_cpu_s"],
            curve,
            meta["commit"],
            lambda out: ga.save_team(out, genes, meta, cfg.frame, cfg.kind),
        )


TRAINER = GATrainer()
