"""Genetic fuzzy training (SPEC §4, paper §4.1): a GA tunes one 116-gene FIS per robot, or
one FIS shared by every robot (*Frontiers*, ``shared=True``).

Read top to bottom: the genome, the knowledge-seeded start, the variation operators, the
batched fitness, then the generation loop with validation, checkpoints and the final pick.

- **Individual**: a team, genes (F, 116) with F = N systems, or F = 1 for the shared GFS
  (its one system is broadcast to the N robots, with robot-frame inputs so the same rules fit
  every robot); see :mod:`cable_mj.fuzzy` for the layout. Always kept in canonical form.
  The 35 real genes per FIS get real-valued operators; the 81 rule genes are integers 0..4
  and get integer operators only (block crossover copies them, mutation steps them to a
  neighbouring output set), so they never drift between values.
- **Fitness**: the mean Eqn 2 cost over the training scenarios on the twin; the whole
  population is ONE batched ``run_episodes`` call per generation (P x K episodes).
- **Scenarios**: the standard train targets of the regular N-robot layout; optionally (meant
  for the shared GFS, still "trained on N robots") some of them again with one dead motor
  (robot k mod N at 0 V) and some targets on random layouts around the object, so the GA
  cannot exploit the regular polygon or a team where every robot pulls. The validation set
  is built the same way from the validation split. The shipped shared GFS uses random layouts
  only: a dead motor at 0 V lets its cable creep out, and to keep the object still the GA
  then learns to let every cable creep (mean tension 48 -> 19 N over 20 s, invisible to Eqn 2
  and to the 20 s success test), which lost 17/100 random 3-robot layouts; trained without
  them the team keeps its tension and still survives a dead motor.
- **GA** (hand-written: the genome is mixed real/integer, which CMA-ES does not model, and
  a GA is what the paper uses): elitism, tournament selection, block-uniform crossover,
  Gaussian mutation with a scale-free step (see :func:`mutate`) and +-1 rule mutation.
- **Knowledge-seeded start**: the paper notes "some of the rules can be predefined"; part
  of the initial population are noisy copies of a hand-written FIS that says "reel in when
  rho > 0, let out when rho < 0, hold otherwise" with narrow rho sets around 0 (the 2 cm
  arrival radius is 0.04 in scaled rho). The rest is uniformly random.
- **Validation and pick**: each generation's best is also scored on the validation set; the
  shipped team is the generation best with the most strict validation successes (SPEC §5),
  ties broken by the lowest train + validation cost. Eqn 2 barely punishes a late drift out of
  the 2 cm radius (the first shipped gfs3 lost a test target that way), success does.
- **Checkpoints** every few generations hold the population, its costs, the history and the
  RNG state, written atomically, so ``--resume`` continues a killed run to the same result.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from cable_mj import fuzzy, training
from cable_mj.controller_io import git_commit, save_controller
from cable_mj.errors import CableMJError
from cable_mj.params import CableParams
from cable_mj.rollout import run_episodes
from cable_mj.scenarios import irregular_scenarios, scenario_set


@dataclasses.dataclass(frozen=True)
class GAConfig:
    """Everything that determines a training run (same config and seed, same result)."""

    #: Team size N.
    robots: int = 3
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

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value, kind = getattr(self, f.name), bool if f.type in ("bool", bool) else \
                float if f.type in ("float", float) else int
            ok = isinstance(value, bool) if kind is bool else \
                isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) \
                and (kind is float or float(value).is_integer())
            if not ok:
                raise CableMJError(f"GA setting {f.name} must be a finite {kind.__name__}, got {value!r}")
        if self.robots < 3:
            raise CableMJError(f"robots must be an integer >= 3, got {self.robots}")
        if self.population < self.elite + 2 or self.population < self.tournament:
            raise CableMJError(f"population must be at least {max(self.elite + 2, self.tournament)}, got {self.population}")
        for name in ("scenarios", "validation", "generations", "tournament", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise CableMJError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("dead_motor", "irregular", "elite", "seed"):
            if getattr(self, name) < 0:
                raise CableMJError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("crossover_rate", "mutation_rate", "rule_mutation_rate", "seeded_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise CableMJError(f"{name} must lie in [0, 1], got {getattr(self, name)}")

    @classmethod
    def for_team(cls, robots: int, **settings) -> "GAConfig":
        """The defaults for a team of ``robots``: fewer training targets past N = 3, where each
        episode costs more and 12 targets already cover the workspace's directions."""
        return cls(robots=robots, **{"scenarios": 20 if robots == 3 else 12, **settings})

    @property
    def n_systems(self) -> int:
        """Fuzzy systems per individual: 1 shared, or one per robot."""
        return 1 if self.shared else self.robots

    @property
    def frame(self) -> str:
        """Input frame: robot frame lets one shared system fit every robot (SPEC §3)."""
        return "robot" if self.shared else "world"

    @property
    def kind(self) -> str:
        return "gfs-shared" if self.shared else "gfs"


# -- genome ---------------------------------------------------------------------------------------

def knowledge_seed(params: CableParams) -> np.ndarray:
    """Hand-written FIS (116,): the output follows rho only, out1 let out fast .. out3 hold
    (the home holding voltage) .. out5 reel in fast; rho sets narrow around 0."""
    hold = params.hold_voltage
    inputs = [[-0.02, -0.04, 0.0, 0.04, 0.02]] + [[0.0, -0.5, 0.0, 0.5, 0.0]] * 3
    outputs = [[-12, -12, -6], [-6, hold - 3, hold], [hold - 1, hold, hold + 1], [hold, hold + 3, 8], [6, 12, 12]]
    rules = [{0: 0, 1: 2, 2: 4}[a[0]] for a in fuzzy.RULE_ANTECEDENTS]
    return fuzzy.canonical(np.r_[np.ravel(inputs), np.ravel(outputs), rules])


def random_teams(rng: np.random.Generator, count: int, n_systems: int) -> np.ndarray:
    """Uniformly random canonical teams, (count, F, 116)."""
    shape = (count, n_systems)
    real = rng.uniform(fuzzy.REAL_LOW, fuzzy.REAL_HIGH, shape + (fuzzy.N_REAL_GENES,))
    rules = rng.integers(0, fuzzy.N_OUTPUT_SETS, shape + (fuzzy.N_RULES,))
    return fuzzy.canonical(np.concatenate([real, rules], axis=-1))


def initial_population(cfg: GAConfig, params: CableParams, rng: np.random.Generator) -> np.ndarray:
    """Knowledge-seeded copies (the first one exact, the rest mutated) plus random teams."""
    n_seeded = int(round(cfg.seeded_fraction * cfg.population))
    seeded = np.broadcast_to(knowledge_seed(params), (n_seeded, cfg.n_systems, fuzzy.N_GENES)).copy()
    if n_seeded > 1:
        seeded[1:] = mutate(seeded[1:], rng, 0.3, 0.1)
    return np.concatenate([seeded, random_teams(rng, cfg.population - n_seeded, cfg.n_systems)])


# -- variation ------------------------------------------------------------------------------------

def tournament(costs: np.ndarray, rng: np.random.Generator, count: int, size: int) -> np.ndarray:
    """Indices of ``count`` winners of ``size``-way tournaments (lowest cost wins)."""
    entrants = rng.integers(0, len(costs), (count, size))
    return entrants[np.arange(count), np.argmin(costs[entrants], axis=1)]


def crossover(a: np.ndarray, b: np.ndarray, rng: np.random.Generator, rate: float) -> np.ndarray:
    """Block-uniform crossover per robot FIS: each input's points, each output set and each
    rule comes whole from one parent, so no triangle is assembled from two parents' vertices."""
    take_b = rng.random(a.shape[:-1] + (fuzzy.GENE_BLOCKS.max() + 1,)) < 0.5
    take_b &= (rng.random(a.shape[0]) < rate)[:, None, None]
    return np.where(take_b[..., fuzzy.GENE_BLOCKS], b, a)


def mutate(genes: np.ndarray, rng: np.random.Generator, rate: float, rule_rate: float) -> np.ndarray:
    """Gaussian mutation of real genes with a scale-free step, range x 10^U(-3, -0.5): both
    the 1 mm tweaks near rho = 0 and the volt-sized moves of output sets stay likely. Rule
    genes step to a neighbouring output set (sets are ordered by peak, so that is a small
    change of action), clipped to 0..4."""
    genes = genes.copy()
    real, rules = genes[..., :fuzzy.N_REAL_GENES], genes[..., fuzzy.RULE_GENES]
    low, high = fuzzy.REAL_LOW, fuzzy.REAL_HIGH
    hit = rng.random(real.shape) < rate
    step = (high - low) * 10.0 ** rng.uniform(-3.0, -0.5, real.shape) * rng.standard_normal(real.shape)
    real[...] = np.clip(real + np.where(hit, step, 0.0), low, high)
    hit = rng.random(rules.shape) < rule_rate
    rules[...] = np.clip(rules + hit * rng.choice([-1, 1], rules.shape), 0, fuzzy.N_OUTPUT_SETS - 1)
    return fuzzy.canonical(genes)


def next_generation(pop: np.ndarray, costs: np.ndarray, cfg: GAConfig, rng: np.random.Generator) -> np.ndarray:
    """Elites unchanged first, then children of tournament-selected parents."""
    order = np.argsort(costs, kind="stable")
    n_children = cfg.population - cfg.elite
    mums = pop[tournament(costs, rng, n_children, cfg.tournament)]
    dads = pop[tournament(costs, rng, n_children, cfg.tournament)]
    children = mutate(crossover(mums, dads, rng, cfg.crossover_rate), rng, cfg.mutation_rate, cfg.rule_mutation_rate)
    return np.concatenate([pop[order[:cfg.elite]], children])


# -- scenarios and fitness ------------------------------------------------------------------------

class Scenarios(NamedTuple):
    """Training or validation episodes: targets (K, 2), optional per-scenario layouts
    (K, N, 2) and dead motors (K, N) (None: the regular polygon, every motor working)."""

    targets: np.ndarray
    layouts: np.ndarray | None
    dead: np.ndarray | None

    def tiled(self, reps: int) -> dict:
        """``run_episodes`` arguments for ``reps`` individuals x these K scenarios."""
        def tile(a):
            return None if a is None else np.tile(a, (reps,) + (1,) * (a.ndim - 1))
        return {"targets": tile(self.targets), "layouts": tile(self.layouts), "dead": tile(self.dead)}


#: Seeds of the random layouts per split, far from the study's test layouts (seed 0).
LAYOUT_SEEDS = {"train": 1001, "validation": 1002}


def make_scenarios(cfg: GAConfig, params: CableParams, split: str) -> Scenarios:
    """The split's regular targets, then ``cfg.dead_motor`` of them again with robot k mod N
    dead, then ``cfg.irregular`` targets each on its own random layout."""
    targets = scenario_set(params, split, cfg.scenarios if split == "train" else cfg.validation)
    if not (cfg.dead_motor or cfg.irregular):
        return Scenarios(targets, None, None)
    k, n, d = len(targets), cfg.robots, cfg.dead_motor
    layouts, extra = irregular_scenarios(n, cfg.irregular, LAYOUT_SEEDS[split])
    dead = np.zeros((k + d + cfg.irregular, n), dtype=bool)
    dead[k + np.arange(d), np.arange(d) % n] = True
    all_layouts = np.concatenate([np.broadcast_to(params.robots, (k + d, n, 2)), layouts.reshape(-1, n, 2)])
    return Scenarios(np.concatenate([targets, targets[np.arange(d) % k], extra]), all_layouts, dead)


def scores(params: CableParams, teams: np.ndarray, scen: Scenarios, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """Mean Eqn 2 cost and strict successes of each team (P, F, 116) over the K scenarios: one
    batched rollout of P x K episodes, row p*K + k = team p on scenario k."""
    p, k = len(teams), len(scen.targets)
    policy = fuzzy.team_policy(np.repeat(teams, k, axis=0), params, frame)
    episodes = run_episodes(params, policy, backend="twin", **scen.tiled(p))
    return episodes.cost.reshape(p, k).mean(axis=1), episodes.success.reshape(p, k).sum(axis=1)


# -- training loop --------------------------------------------------------------------------------

@dataclasses.dataclass
class RunState:
    """Everything a checkpoint holds: enough to continue exactly where the run stopped."""

    generation: int             # generations completed
    population: np.ndarray      # (P, N, 116), evaluated
    costs: np.ndarray           # (P,) mean training cost
    best: np.ndarray            # (G_done, N, 116) each generation's best team
    best_train: np.ndarray      # (G_done,)
    best_validation: np.ndarray  # (G_done,)
    best_successes: np.ndarray  # (G_done,) strict validation successes
    mean_train: np.ndarray      # (G_done,)
    rng_state: dict
    wall_s: float
    cpu_s: float                # process CPU time: on a shared machine wall time mostly measures the others


#: RunState's arrays, in checkpoint order (the rest is the run record's progress).
_ARRAYS = ("population", "costs", "best", "best_train", "best_validation", "best_successes", "mean_train")


def _checkpoint_config(cfg: GAConfig, params: CableParams) -> dict:
    """What a checkpoint must match to be resumed: the GA settings and the physics."""
    return {**dataclasses.asdict(cfg), "params": training.params_record(params)}


def save_checkpoint(out, cfg: GAConfig, params: CableParams, state: RunState) -> None:
    """Atomic npz: a crash mid-write leaves the previous checkpoint."""
    progress = {"generation": state.generation, "rng_state": state.rng_state, "wall_s": state.wall_s,
                "cpu_s": state.cpu_s}
    training.save_checkpoint(out, _checkpoint_config(cfg, params), {k: getattr(state, k) for k in _ARRAYS}, progress)


def load_checkpoint(path, cfg: GAConfig, params: CableParams) -> RunState:
    """The saved state, after checking it belongs to a run with the same configuration and
    that every array has the shape that configuration gives."""
    arrays, progress = training.load_checkpoint(path, _checkpoint_config(cfg, params), _ARRAYS)
    path = training.path_of(path)
    try:
        generation, rng_state = int(progress["generation"]), progress["rng_state"]
        wall_s, cpu_s = float(progress["wall_s"]), float(progress["cpu_s"])
    except (KeyError, TypeError, ValueError):
        raise CableMJError(f"checkpoint {path}: its progress record is incomplete") from None
    if not 0 < generation <= cfg.generations:
        raise CableMJError(f"checkpoint {path}: generation {generation} is not in 1..{cfg.generations}")
    team = (cfg.n_systems, fuzzy.N_GENES)
    shapes = {"population": (cfg.population, *team), "costs": (cfg.population,), "best": (generation, *team)}
    for name in _ARRAYS:
        training.check_array(path, name, arrays[name], shapes.get(name, (generation,)))
    return RunState(generation=generation, rng_state=rng_state, wall_s=wall_s, cpu_s=cpu_s, **arrays)


def _validate(params, best, validation: Scenarios, state: RunState, frame: str) -> tuple[float, int]:
    """Validation cost and successes of this generation's best, reused when it is unchanged."""
    if len(state.best) and np.array_equal(state.best[-1], best):
        return float(state.best_validation[-1]), int(state.best_successes[-1])
    cost, successes = scores(params, best[None], validation, frame)
    return float(cost[0]), int(successes[0])


def _record(state: RunState, best, train, val, successes, mean) -> None:
    state.best = np.concatenate([state.best, best[None]])
    state.best_train = np.r_[state.best_train, train]
    state.best_validation = np.r_[state.best_validation, val]
    state.best_successes = np.r_[state.best_successes, successes]
    state.mean_train = np.r_[state.mean_train, mean]


def _start(cfg: GAConfig, params: CableParams, scen: Scenarios) -> tuple[RunState, np.random.Generator]:
    rng = np.random.default_rng(cfg.seed)
    pop = initial_population(cfg, params, rng)
    empty = np.zeros(0)
    state = RunState(0, pop, scores(params, pop, scen, cfg.frame)[0], np.zeros((0,) + pop.shape[1:]), empty, empty,
                     empty, empty, rng.bit_generator.state, 0.0, 0.0)
    return state, rng


def final_pick(state: RunState) -> int:
    """Generation whose best has the most validation successes, then the lowest train +
    validation cost (SPEC §4: the final pick uses both sets)."""
    return int(np.lexsort((state.best_train + state.best_validation, -state.best_successes))[0])


def train(cfg: GAConfig, checkpoint=None, resume: bool = False, progress: bool = True,
          params: CableParams | None = None):
    """Run the GA (physics ``params``, default the standard ones for ``cfg.robots``); returns
    (picked team (F, 116), RunState, metadata dict). ``checkpoint``: a path or a claimed
    :class:`~cable_mj.outputs.OutputFile`."""
    params = CableParams(n_robots=cfg.robots) if params is None else params
    if params.n_robots != cfg.robots:
        raise CableMJError(f"GA for {cfg.robots} robots given parameters of {params.n_robots}")
    scen, validation = make_scenarios(cfg, params, "train"), make_scenarios(cfg, params, "validation")
    t0, c0, commit = time.perf_counter(), time.process_time(), git_commit()  # the code that runs, not HEAD at the end
    if resume:
        state = load_checkpoint(checkpoint, cfg, params)
        rng = np.random.default_rng()
        try:
            rng.bit_generator.state = state.rng_state
        except (TypeError, ValueError, KeyError):
            raise CableMJError(f"checkpoint {training.path_of(checkpoint)}: unreadable random generator state") from None
    else:
        state, rng = _start(cfg, params, scen)
    wall0, cpu0 = state.wall_s, state.cpu_s
    bar = tqdm(total=cfg.generations, initial=state.generation, disable=not progress, unit="gen", desc=f"{cfg.kind} N={cfg.robots}")
    while state.generation < cfg.generations:
        if state.generation > 0:  # generation 0 is the initial population
            pop = next_generation(state.population, state.costs, cfg, rng)
            costs = np.r_[np.sort(state.costs)[:cfg.elite], scores(params, pop[cfg.elite:], scen, cfg.frame)[0]]
            state.population, state.costs = pop, costs
        i = int(np.argmin(state.costs))
        best = state.population[i]
        val, successes = _validate(params, best, validation, state, cfg.frame)
        _record(state, best, state.costs[i], val, successes, state.costs.mean())
        state.generation += 1
        state.rng_state = rng.bit_generator.state
        state.wall_s = wall0 + time.perf_counter() - t0
        state.cpu_s = cpu0 + time.process_time() - c0
        bar.update()
        bar.set_postfix(best=f"{state.costs[i]:.4f}", mean=f"{state.costs.mean():.3f}", val=f"{val:.4f}", ok=successes)
        if checkpoint and (state.generation % cfg.checkpoint_every == 0 or state.generation == cfg.generations):
            save_checkpoint(checkpoint, cfg, params, state)
    bar.close()
    pick = final_pick(state)
    result = {"picked_generation": pick, "train_cost": float(state.best_train[pick]),
              "validation_cost": float(state.best_validation[pick]),
              "validation_successes": f"{int(state.best_successes[pick])}/{len(validation.targets)}",
              "universe_points": fuzzy.UNIVERSE_SIZE}
    metadata = training.training_metadata(cfg.kind, dataclasses.asdict(cfg), params, commit=commit,
                                          train_scenarios=len(scen.targets), wall_s=state.wall_s,
                                          cpu_s=state.cpu_s, result=result)
    return state.best[pick], state, metadata


def save_team(out, genes: np.ndarray, metadata: dict, frame: str = "world", kind: str = "gfs"):
    """Write a trained team as a human-readable controller file; a ``gfs-shared`` file holds
    one system and serves any team size (``n_robots`` null)."""
    controller = {"frame": frame, "systems": [fuzzy.fis_to_dict(g, frame) for g in genes]}
    return save_controller(out, kind, None if kind == "gfs-shared" else len(genes), controller, metadata)
