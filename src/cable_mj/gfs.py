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
import io
import json
import time
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from tqdm import tqdm

from cable_mj import fuzzy
from cable_mj.atomic import write_bytes_atomic
from cable_mj.controller_io import git_commit, save_controller
from cable_mj.errors import CableMJError
from cable_mj.params import CableParams
from cable_mj.rollout import run_episodes
from cable_mj.scenarios import irregular_scenarios, scenario_set


@dataclasses.dataclass(frozen=True)
class GAConfig:
    """Everything that determines a training run (same config and seed, same result)."""

    robots: int = 3
    #: One FIS broadcast to every robot (robot-frame inputs) instead of one per robot.
    shared: bool = False
    scenarios: int = 20
    validation: int = 20
    #: Extra train (and validation) scenarios with one dead motor, and on random layouts.
    dead_motor: int = 0
    irregular: int = 0
    population: int = 40
    generations: int = 60
    seed: int = 0
    elite: int = 2
    tournament: int = 3
    crossover_rate: float = 0.9
    #: Probability that a real gene / a rule gene is mutated in a child.
    mutation_rate: float = 0.08
    rule_mutation_rate: float = 0.03
    #: Share of the initial population that are noisy copies of the knowledge seed.
    seeded_fraction: float = 0.5
    checkpoint_every: int = 5

    def __post_init__(self):
        if self.population < self.elite + 2 or self.population < self.tournament:
            raise CableMJError(f"population must be at least {max(self.elite + 2, self.tournament)}, got {self.population}")
        for name in ("scenarios", "validation", "generations"):
            if getattr(self, name) < 1:
                raise CableMJError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("dead_motor", "irregular"):
            if getattr(self, name) < 0:
                raise CableMJError(f"{name} must be >= 0, got {getattr(self, name)}")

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

#: Lower/upper bound of each real gene (input points on [-1, 1], output vertices on +-12 V).
LOW = np.r_[np.full(20, -1.0), np.full(15, -fuzzy.OUTPUT_RANGE)]
HIGH = -LOW
#: Crossover block of each gene: an input's 5 points, an output set's 3 vertices, one rule.
BLOCKS = np.r_[np.repeat(np.arange(4), 5), 4 + np.repeat(np.arange(5), 3), 9 + np.arange(fuzzy.N_RULES)]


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
    real = rng.uniform(LOW, HIGH, shape + (35,))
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
    take_b = rng.random(a.shape[:-1] + (BLOCKS.max() + 1,)) < 0.5
    take_b &= (rng.random(a.shape[0]) < rate)[:, None, None]
    return np.where(take_b[..., BLOCKS], b, a)


def mutate(genes: np.ndarray, rng: np.random.Generator, rate: float, rule_rate: float) -> np.ndarray:
    """Gaussian mutation of real genes with a scale-free step, range x 10^U(-3, -0.5): both
    the 1 mm tweaks near rho = 0 and the volt-sized moves of output sets stay likely. Rule
    genes step to a neighbouring output set (sets are ordered by peak, so that is a small
    change of action), clipped to 0..4."""
    genes = genes.copy()
    real, rules = genes[..., :35], genes[..., 35:]
    hit = rng.random(real.shape) < rate
    step = (HIGH - LOW) * 10.0 ** rng.uniform(-3.0, -0.5, real.shape) * rng.standard_normal(real.shape)
    real[...] = np.clip(real + np.where(hit, step, 0.0), LOW, HIGH)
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


def save_checkpoint(path: Path, cfg: GAConfig, state: RunState) -> None:
    """Atomic npz: a crash mid-write leaves the previous checkpoint."""
    buf = io.BytesIO()
    arrays = {f.name: getattr(state, f.name) for f in dataclasses.fields(state) if f.name not in ("rng_state",)}
    np.savez(buf, config=json.dumps(dataclasses.asdict(cfg)), rng_state=json.dumps(state.rng_state), **arrays)
    write_bytes_atomic(path, buf.getvalue())


def load_checkpoint(path: Path, cfg: GAConfig) -> RunState:
    """The saved state, after checking it belongs to a run with the same configuration."""
    try:
        with np.load(path) as data:
            saved = json.loads(str(data["config"]))
            fields = {f.name: data[f.name] for f in dataclasses.fields(RunState) if f.name != "rng_state"}
            rng_state = json.loads(str(data["rng_state"]))
    except FileNotFoundError:
        raise CableMJError(f"no checkpoint to resume at {path}") from None
    except (OSError, ValueError, KeyError) as err:
        raise CableMJError(f"checkpoint {path} is corrupt ({err})") from None
    if saved != dataclasses.asdict(cfg):
        diff = sorted(k for k in saved if saved[k] != dataclasses.asdict(cfg).get(k))
        raise CableMJError(f"checkpoint {path} is from a run with different settings ({', '.join(diff)})")
    fields["generation"] = int(fields["generation"])
    fields["wall_s"], fields["cpu_s"] = float(fields["wall_s"]), float(fields["cpu_s"])
    return RunState(rng_state=rng_state, **fields)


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


def train(cfg: GAConfig, checkpoint: Path | None = None, resume: bool = False, progress: bool = True):
    """Run the GA; returns (picked team (F, 116), RunState, metadata dict)."""
    params = CableParams(n_robots=cfg.robots)
    scen, validation = make_scenarios(cfg, params, "train"), make_scenarios(cfg, params, "validation")
    t0, c0, commit = time.perf_counter(), time.process_time(), git_commit()  # the code that runs, not HEAD at the end
    if resume:
        state = load_checkpoint(checkpoint, cfg)
        rng = np.random.default_rng()
        rng.bit_generator.state = state.rng_state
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
            save_checkpoint(checkpoint, cfg, state)
    bar.close()
    pick = final_pick(state)
    metadata = {**dataclasses.asdict(cfg), "picked_generation": pick, "train_cost": float(state.best_train[pick]),
                "validation_cost": float(state.best_validation[pick]),
                "validation_successes": f"{int(state.best_successes[pick])}/{len(validation.targets)}",
                "train_scenarios": len(scen.targets), "training_wall_s": round(state.wall_s, 1),
                "training_cpu_s": round(state.cpu_s, 1),
                "commit": commit, "backend": "twin", "universe_points": fuzzy.UNIVERSE_SIZE}
    return state.best[pick], state, metadata


def save_team(path: Path, genes: np.ndarray, metadata: dict, frame: str = "world", kind: str = "gfs") -> Path:
    """Write a trained team as a human-readable controller file; a ``gfs-shared`` file holds
    one system and serves any team size (``n_robots`` null)."""
    controller = {"frame": frame, "robots": [fuzzy.fis_to_dict(g, frame) for g in genes]}
    return save_controller(path, kind, None if kind == "gfs-shared" else len(genes), controller, metadata)


# -- command line (registered by cable_mj.commands.train) -----------------------------------------

def add_train_parser(sub) -> None:
    """``cable-mj train gfs``."""
    d = GAConfig()
    p = sub.add_parser("gfs", help="train one genetic fuzzy system per robot, or one shared by all (GA on the twin)")
    p.add_argument("--robots", type=int, default=d.robots)
    p.add_argument("--shared", action="store_true", help="one FIS for every robot, robot-frame inputs (Frontiers)")
    p.add_argument("--scenarios", type=int, default=None, help="training targets (default: 20 for N=3, 12 otherwise)")
    p.add_argument("--dead-motor", type=int, default=d.dead_motor,
                   help="extra train/validation scenarios with one dead motor (robot k mod N)")
    p.add_argument("--irregular", type=int, default=d.irregular,
                   help="extra train/validation targets, each on a random layout around the object")
    p.add_argument("--population", type=int, default=d.population)
    p.add_argument("--generations", type=int, default=d.generations)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--out", type=Path, default=None, help="controller file (default: runs/gfsN.json)")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: OUT with suffix .ckpt.npz")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument("--threads", type=int, default=1,
                   help="numba threads (default 1: a rollout is ~10^4 short parallel regions, and on a shared "
                        "machine each waits for a descheduled thread, 10-20x slower; run trainings side by side)")
    p.set_defaults(func=run)


def run(args) -> int:
    numba.set_num_threads(args.threads)
    scenarios = args.scenarios if args.scenarios is not None else (20 if args.robots == 3 else 12)
    cfg = GAConfig(robots=args.robots, shared=args.shared, scenarios=scenarios, dead_motor=args.dead_motor,
                   irregular=args.irregular, population=args.population, generations=args.generations, seed=args.seed)
    out = args.out or Path("runs") / ("gfs-shared.json" if cfg.shared else f"gfs{args.robots}.json")
    checkpoint = args.checkpoint or out.with_suffix(".ckpt.npz")
    genes, _, metadata = train(cfg, checkpoint, args.resume)
    save_team(out, genes, metadata, cfg.frame, cfg.kind)
    print(f"wrote {out}: train cost {metadata['train_cost']:.4f}, validation {metadata['validation_cost']:.4f}, "
          f"{metadata['training_wall_s']:.0f} s")
    return 0
