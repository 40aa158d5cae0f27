"""Genetic fuzzy training (paper §4.1): a GA tunes one 116-gene FIS per robot, or
one FIS shared by every robot (*Frontiers*, ``shared=True``).

Read top to bottom: the genome, the knowledge-seeded start, the variation operators, the
batched fitness, then the generation loop with validation, checkpoints and the final pick.

- **Individual**: a team, genes (F, 116) with F = N systems, or F = 1 for the shared GFS
  (its one system is broadcast to the N robots, with robot-frame inputs so the same rules fit
  every robot); see :mod:`cable_mj.methods.gfs.fuzzy` for the layout. Always kept in canonical form.
  The 35 real genes per FIS get real-valued operators; the 81 rule genes are integers 0..4
  and get integer operators only (block crossover copies them, mutation steps them to a
  neighbouring output set), so they never drift between values.
- **Fitness**: the mean of the objective J over the training scenarios on the twin
  (:mod:`cable_mj.methods.objective`: Eqn 2, the paper's term, plus the share of the episode spent
  outside the 2 cm radius, a failed strict success, and the mean |dV| per period; weights
  ``outside_weight``, ``failure_weight``, ``effort_weight``, all 0 for the paper's Eqn 2
  alone). The whole population is ONE batched ``run_episodes`` call per generation (P x K
  episodes).
- **Scenarios**: the task's standard train episodes (:func:`cable_mj.envs.tasks.standard_targets`
  and the task's seeded draws of physics, delay and noise; ``reach``: the paper's targets of
  the regular N-robot layout); optionally (meant for the shared GFS, still "trained on N
  robots") some of them again with one dead motor (robot k mod N at 0 V) and some targets on
  random layouts around the object, so the GA cannot exploit the regular polygon or a team
  where every robot pulls. The validation set is built the same way from the validation split.
  The reach-trained shared GFS uses random layouts only: a dead motor at 0 V lets its cable
  creep out, and to keep the object still the GA then learns to let every cable creep (mean
  tension 48 -> 19 N over 20 s, invisible to Eqn 2 and to the 20 s success test), which lost
  17/100 random 3-robot layouts; trained without them the team keeps its tension and still
  survives a dead motor.
- **GA** (hand-written: the genome is mixed real/integer, which CMA-ES does not model, and
  a GA is what the paper uses): elitism, tournament selection, block-uniform crossover,
  Gaussian mutation with a scale-free step (see :func:`mutate`) and +-1 rule mutation.
- **Knowledge-seeded start**: the paper notes "some of the rules can be predefined"; part
  of the initial population are noisy copies of a hand-written FIS that says "reel in when
  rho > 0, let out when rho < 0, hold otherwise" with narrow rho sets around 0 (the 2 cm
  arrival radius is 0.04 in scaled rho). The rest is uniformly random.
- **Validation and pick**: each generation's best is also scored on the validation set; the
  shipped team is the generation best with the most strict validation successes (docs/protocol.md),
  ties broken by the lowest train + validation objective. With Eqn 2 alone the GA lowered the
  training cost while validation successes fell (a late drift out of the 2 cm radius costs
  Eqn 2 almost nothing); the outside and failure terms make the objective count what success
  counts. Every generation's best is kept as the learning curve (train and validation
  objective, Eqn 2 cost, strict successes, mean arrival), saved in the controller's metadata.
- **Checkpoints** every few generations hold the population, its costs, the history and the
  RNG state, written atomically, so ``--resume`` continues a killed run to the same result.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from cable_mj.envs.policy import DecentralisedPolicy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import SPLIT_SEEDS, irregular_scenarios
from cable_mj.envs.tasks import get_task, standard_rng, standard_targets
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import git_commit, save_controller
from cable_mj.io.outputs import path_of
from cable_mj.methods import training
from cable_mj.methods.gfs import fuzzy
from cable_mj.methods.gfs.config import GAConfig
from cable_mj.methods.objective import episode_objective
from cable_mj.physics.params import CableParams

# -- genome ---------------------------------------------------------------------------------------


def knowledge_seed(params: CableParams) -> np.ndarray:
    """Hand-written FIS (116,): the output follows rho only, out1 let out fast .. out3 hold
    (the home holding voltage) .. out5 reel in fast; rho sets narrow around 0."""
    hold = params.hold_voltage
    inputs = [[-0.02, -0.04, 0.0, 0.04, 0.02]] + [[0.0, -0.5, 0.0, 0.5, 0.0]] * 3
    outputs: list[list[float]] = [
        [-12, -12, -6],
        [-6, hold - 3, hold],
        [hold - 1, hold, hold + 1],
        [hold, hold + 3, 8],
        [6, 12, 12],
    ]
    rules = [{0: 0, 1: 2, 2: 4}[a[0]] for a in fuzzy.RULE_ANTECEDENTS]
    return fuzzy.canonical(np.r_[np.ravel(inputs), np.ravel(outputs), rules])


def knowledge_seed_policy(params: CableParams) -> DecentralisedPolicy:
    """The knowledge seed as every robot's controller (the method ``knowledge-seed``)."""
    return fuzzy.team_policy(knowledge_seed(params)[None], params, "world", name="knowledge-seed")


def random_teams(rng: np.random.Generator, count: int, n_systems: int) -> np.ndarray:
    """Uniformly random canonical teams, (count, F, 116)."""
    shape = (count, n_systems)
    real = rng.uniform(fuzzy.REAL_LOW, fuzzy.REAL_HIGH, shape + (fuzzy.N_REAL_GENES,))
    rules = rng.integers(0, fuzzy.N_OUTPUT_SETS, shape + (fuzzy.N_RULES,))
    return fuzzy.canonical(np.concatenate([real, rules], axis=-1))


def broadcast_seed(cfg: GAConfig, params: CableParams) -> np.ndarray:
    """The knowledge seed as a team of the run, (F, 116)."""
    return np.broadcast_to(knowledge_seed(params), (cfg.n_systems, fuzzy.N_GENES)).copy()


def initial_population(cfg: GAConfig, params: CableParams, rng: np.random.Generator) -> np.ndarray:
    """Knowledge-seeded copies (the first one exact, the rest mutated) plus random teams."""
    n_seeded = int(round(cfg.seeded_fraction * cfg.population))
    seeded = np.broadcast_to(broadcast_seed(cfg, params), (n_seeded, cfg.n_systems, fuzzy.N_GENES)).copy()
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
    take_b = rng.random(size=a.shape[:-1] + (int(fuzzy.GENE_BLOCKS.max()) + 1,)) < 0.5
    take_b &= np.asarray(rng.random(size=a.shape[0]) < rate)[:, None, None]
    return np.where(take_b[..., fuzzy.GENE_BLOCKS], b, a)


def mutate(genes: np.ndarray, rng: np.random.Generator, rate: float, rule_rate: float) -> np.ndarray:
    """Gaussian mutation of real genes with a scale-free step, range x 10^U(-3, -0.5): both
    the 1 mm tweaks near rho = 0 and the volt-sized moves of output sets stay likely. Rule
    genes step to a neighbouring output set (sets are ordered by peak, so that is a small
    change of action), clipped to 0..4."""
    genes = genes.copy()
    real, rules = genes[..., : fuzzy.N_REAL_GENES], genes[..., fuzzy.RULE_GENES]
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
    return np.concatenate([pop[order[: cfg.elite]], children])


# -- scenarios and fitness ------------------------------------------------------------------------


class Scenarios(NamedTuple):
    """Training or validation episodes of one team size: its nominal system ``params``, targets
    (K, 2), and per scenario (None: the same for all) its system (a CableParams: the task's
    draw, a random layout), dead motors (K, N), control delay (K,) and sensor noise (K,), the
    noise seeded by ``seed``. A split is a tuple of them, one per team size trained on."""

    params: CableParams
    targets: np.ndarray
    physics: list | None
    dead: np.ndarray | None
    delay: np.ndarray | None
    noise: np.ndarray | None
    seed: int | None

    def tiled(self, reps: int) -> dict:
        """``run_episodes`` arguments for ``reps`` individuals x these K scenarios."""

        def tile(a):
            return None if a is None else np.tile(a, (reps,) + (1,) * (a.ndim - 1))

        return {
            "targets": tile(self.targets),
            "physics": None if self.physics is None else self.physics * reps,
            "dead": tile(self.dead),
            "delay": tile(self.delay),
            "noise": tile(self.noise),
            "seed": self.seed,
        }


#: Seeds of the random layouts per split, far from the study's test layouts (seed 0).
LAYOUT_SEEDS = {"train": 1001, "validation": 1002}


def team_systems(cfg: GAConfig, params: CableParams) -> list[CableParams]:
    """The nominal system of each team size trained on: ``params`` (``cfg.robots``), then the
    same physics for each of ``cfg.more_robots``."""
    if cfg.more_robots and params.robot_positions is not None:
        raise CableMJError("more_robots needs the regular layout (no robot_positions)")
    return [params] + [params.replace(n_robots=n) for n in cfg.more_robots]


def make_scenarios(cfg: GAConfig, params: CableParams, split: str) -> tuple[Scenarios, ...]:
    """Per team size (:func:`team_systems`): the task's standard targets of the split, then
    ``cfg.dead_motor`` of them again with robot k mod N dead, then ``cfg.irregular`` targets each
    on its own random layout; every scenario gets its own draw of the task's physics, delay and
    noise."""
    return tuple(_team_scenarios(cfg, p, split) for p in team_systems(cfg, params))


def _team_scenarios(cfg: GAConfig, params: CableParams, split: str) -> Scenarios:
    task = get_task(cfg.task)
    targets = standard_targets(task, params, split, cfg.scenarios if split == "train" else cfg.validation)
    k, n, d = len(targets), params.n_robots, cfg.dead_motor
    layouts, extra = irregular_scenarios(n, cfg.irregular, LAYOUT_SEEDS[split])
    total = k + d + cfg.irregular
    draw = task.draw(params, total, standard_rng(task, n, split))
    physics = draw.physics
    if cfg.irregular:
        physics = list(physics or [params] * total)
        for j, layout in enumerate(layouts):
            physics[k + d + j] = physics[k + d + j].replace(robot_positions=tuple(map(tuple, layout)))
    dead = None
    if d or cfg.irregular:
        dead = np.zeros((total, n), dtype=bool)
        dead[k + np.arange(d), np.arange(d) % n] = True
    return Scenarios(
        params,
        np.concatenate([targets, targets[np.arange(d) % k], extra.reshape(-1, 2)]),
        physics,
        dead,
        draw.delay,
        draw.noise,
        SPLIT_SEEDS[split] if draw.noise is not None else None,
    )


def size(split: tuple[Scenarios, ...]) -> int:
    """Episodes in a split, over its team sizes."""
    return sum(len(s.targets) for s in split)


#: What :func:`scores` reports per team, in this order: objective J, Eqn 2 cost, strict
#: successes (counts), mean arrival time (s, over the episodes that arrived).
METRICS = ("objective", "eqn2", "successes", "arrival_s")


def scores(cfg: GAConfig, teams: np.ndarray, split: tuple[Scenarios, ...]) -> np.ndarray:
    """(P, 4) the :data:`METRICS` of each team (P, F, 116) over a split's scenarios (every team
    size): one batched rollout of P x K episodes per team size, row p*K + k = team p on
    scenario k; means over all of the split's episodes."""
    p = len(teams)
    objective: list[np.ndarray] = []
    eqn2: list[np.ndarray] = []
    success: list[np.ndarray] = []
    arrival_parts: list[np.ndarray] = []
    for scen in split:
        k = len(scen.targets)
        policy = fuzzy.team_policy(np.repeat(teams, k, axis=0), scen.params, cfg.frame)
        episodes = run_episodes(scen.params, policy, backend="twin", compiled=True, **scen.tiled(p))
        objective.append(
            episode_objective(episodes, scen.params, cfg.outside_weight, cfg.failure_weight, cfg.effort_weight).reshape(
                p, k
            )
        )
        eqn2.append(episodes.cost.reshape(p, k))
        success.append(episodes.success.reshape(p, k))
        arrival_parts.append(episodes.arrival_time.reshape(p, k))
    arrival = np.concatenate(arrival_parts, axis=1)
    arrived = np.isfinite(arrival).sum(axis=1)
    mean_arrival = np.where(arrived > 0, np.nansum(arrival, axis=1) / np.maximum(arrived, 1), np.nan)
    return np.stack(
        [
            np.concatenate(objective, axis=1).mean(axis=1),
            np.concatenate(eqn2, axis=1).mean(axis=1),
            np.concatenate(success, axis=1).sum(axis=1),
            mean_arrival,
        ],
        axis=1,
    )


# -- training loop --------------------------------------------------------------------------------

#: The learning curve: per generation, its best team's :data:`METRICS` on the training
#: scenarios (``train_*``) and on the validation set (``validation_*``), and the population's
#: mean objective.
CURVE = tuple(f"{split}_{m}" for split in ("train", "validation") for m in METRICS) + ("mean_train_objective",)


@dataclasses.dataclass
class RunState:
    """Everything a checkpoint holds: enough to continue exactly where the run stopped."""

    generation: int  # generations completed
    population: np.ndarray  # (P, F, 116), evaluated
    metrics: np.ndarray  # (P, 4) the population's METRICS on the training scenarios
    best: np.ndarray  # (G_done, F, 116) each generation's best team
    curve: dict  # CURVE name -> (G_done,)
    rng_state: Mapping
    wall_s: float
    cpu_s: float  # process CPU time: on a shared machine wall time mostly measures the others

    @property
    def costs(self) -> np.ndarray:
        """(P,) the population's training objective (what selection reads)."""
        return self.metrics[:, 0]


#: RunState's arrays, in checkpoint order (the rest is the run record's progress).
_ARRAYS = ("population", "metrics", "best") + CURVE


def _checkpoint_config(cfg: GAConfig, params: CableParams) -> dict:
    """What a checkpoint must match to be resumed: the GA settings and the physics (as JSON
    reads them back: tuples are lists)."""
    return json.loads(json.dumps({**dataclasses.asdict(cfg), "params": training.params_record(params)}))


def save_checkpoint(out, cfg: GAConfig, params: CableParams, state: RunState) -> None:
    """Atomic npz: a crash mid-write leaves the previous checkpoint."""
    progress = {
        "generation": state.generation,
        "rng_state": state.rng_state,
        "wall_s": state.wall_s,
        "cpu_s": state.cpu_s,
    }
    arrays = {"population": state.population, "metrics": state.metrics, "best": state.best, **state.curve}
    training.save_checkpoint(out, _checkpoint_config(cfg, params), arrays, progress)


def load_checkpoint(path, cfg: GAConfig, params: CableParams) -> RunState:
    """The saved state, after checking it belongs to a run with the same configuration and
    that every array has the shape that configuration gives."""
    arrays, progress = training.load_checkpoint(path, _checkpoint_config(cfg, params), _ARRAYS)
    path = path_of(path)
    try:
        generation, rng_state = int(progress["generation"]), progress["rng_state"]
        wall_s, cpu_s = float(progress["wall_s"]), float(progress["cpu_s"])
    except (KeyError, TypeError, ValueError):
        raise CableMJError(f"checkpoint {path}: its progress record is incomplete") from None
    if not 0 < generation <= cfg.generations:
        raise CableMJError(f"checkpoint {path}: generation {generation} is not in 1..{cfg.generations}")
    team = (cfg.n_systems, fuzzy.N_GENES)
    shapes = {
        "population": (cfg.population, *team),
        "metrics": (cfg.population, len(METRICS)),
        "best": (generation, *team),
    }
    for name in _ARRAYS:  # a mean arrival is NaN where no episode arrived
        training.check_array(
            path, name, arrays[name], shapes.get(name, (generation,)), allow_nan="arrival" in name or name == "metrics"
        )
    curve = {name: arrays[name] for name in CURVE}
    return RunState(
        generation, arrays["population"], arrays["metrics"], arrays["best"], curve, rng_state, wall_s, cpu_s
    )


def _validate(cfg, best, validation, state: RunState) -> np.ndarray:
    """Validation :data:`METRICS` of this generation's best, reused when it is unchanged."""
    if len(state.best) and np.array_equal(state.best[-1], best):
        return np.array([state.curve[f"validation_{m}"][-1] for m in METRICS])
    return scores(cfg, best[None], validation)[0]


def _record(state: RunState, best, train: np.ndarray, validation: np.ndarray) -> None:
    state.best = np.concatenate([state.best, best[None]])
    values = dict(zip(CURVE, [*train, *validation, state.costs.mean()]))
    state.curve = {name: np.r_[state.curve[name], values[name]] for name in CURVE}


def _start(cfg: GAConfig, params: CableParams, scen) -> tuple[RunState, np.random.Generator]:
    rng = np.random.default_rng(cfg.seed)
    pop = initial_population(cfg, params, rng)
    state = RunState(
        0,
        pop,
        scores(cfg, pop, scen),
        np.zeros((0,) + pop.shape[1:]),
        {name: np.zeros(0) for name in CURVE},
        rng.bit_generator.state,
        0.0,
        0.0,
    )
    return state, rng


def final_pick(state: RunState) -> int:
    """Generation whose best has the most validation successes, then the lowest train +
    validation objective (the final pick uses both sets)."""
    c = state.curve
    return int(np.lexsort((c["train_objective"] + c["validation_objective"], -c["validation_successes"]))[0])


def learning_curve(state: RunState, scen, validation) -> dict:
    """The run's learning curve for the controller's metadata (:func:`cable_mj.methods.training.learning_curve`)."""
    return training.learning_curve(
        "generation",
        np.arange(state.generation),
        {"train": size(scen), "validation": size(validation)},
        **{name: state.curve[name] for name in CURVE},
    )


def train(
    cfg: GAConfig, checkpoint=None, resume: bool = False, progress: bool = True, params: CableParams | None = None
):
    """Run the GA (physics ``params``, default the task's nominal system for ``cfg.robots``);
    returns (picked team (F, 116), RunState, metadata dict). ``checkpoint``: a path or a
    claimed :class:`~cable_mj.io.outputs.OutputFile`."""
    params = get_task(cfg.task).params(n_robots=cfg.robots) if params is None else params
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
            raise CableMJError(f"checkpoint {path_of(checkpoint)}: unreadable random generator state") from None
    else:
        state, rng = _start(cfg, params, scen)
    wall0, cpu0 = state.wall_s, state.cpu_s
    bar = tqdm(
        total=cfg.generations,
        initial=state.generation,
        disable=not progress,
        unit="gen",
        desc=f"{cfg.kind} N={cfg.robots} {cfg.task}",
    )
    while state.generation < cfg.generations:
        if state.generation > 0:  # generation 0 is the initial population
            pop = next_generation(state.population, state.costs, cfg, rng)
            elite = state.metrics[np.argsort(state.costs, kind="stable")[: cfg.elite]]
            state.population = pop
            state.metrics = np.concatenate([elite, scores(cfg, pop[cfg.elite :], scen)])
        i = int(np.argmin(state.costs))
        best = state.population[i]
        val = _validate(cfg, best, validation, state)
        _record(state, best, state.metrics[i], val)
        state.generation += 1
        state.rng_state = rng.bit_generator.state
        state.wall_s = wall0 + time.perf_counter() - t0
        state.cpu_s = cpu0 + time.process_time() - c0
        bar.update()
        bar.set_postfix(
            best=f"{state.costs[i]:.4f}", ok=int(state.metrics[i, 2]), val=f"{val[0]:.4f}", val_ok=int(val[2])
        )
        if checkpoint and (state.generation % cfg.checkpoint_every == 0 or state.generation == cfg.generations):
            save_checkpoint(checkpoint, cfg, params, state)
    bar.close()
    pick = final_pick(state)
    picked = [np.array([state.curve[f"{split}_{m}"][pick] for m in METRICS]) for split in ("train", "validation")]
    seed = broadcast_seed(cfg, params)[None]
    result = {
        "picked_generation": pick,
        **_summary(picked[0], picked[1], size(validation)),
        # the knowledge seed on the same sets: what the GA must beat
        "seed": _summary(scores(cfg, seed, scen)[0], scores(cfg, seed, validation)[0], size(validation)),
        "universe_points": fuzzy.UNIVERSE_SIZE,
    }
    metadata = training.training_metadata(
        cfg.kind,
        dataclasses.asdict(cfg),
        params,
        commit=commit,
        train_scenarios=size(scen),
        wall_s=state.wall_s,
        cpu_s=state.cpu_s,
        result=result,
        curve=learning_curve(state, scen, validation),
        task=cfg.task,
    )
    return state.best[pick], state, metadata


def _summary(train: np.ndarray, validation: np.ndarray, n_validation: int) -> dict:
    """A team's :data:`METRICS` on the train and validation sets, for the metadata."""

    def num(x):
        return None if not np.isfinite(x) else round(float(x), 6)

    (objective, eqn2, successes, _), (v_objective, v_eqn2, v_successes, v_arrival) = train, validation
    return {
        "train_objective": num(objective),
        "train_cost": num(eqn2),
        "train_successes": int(successes),
        "validation_objective": num(v_objective),
        "validation_cost": num(v_eqn2),
        "validation_successes": f"{int(v_successes)}/{n_validation}",
        "validation_arrival_s": num(v_arrival),
    }


def save_team(out, genes: np.ndarray, metadata: dict, frame: str = "world", kind: str = "gfs"):
    """Write a trained team as a human-readable controller file; a ``gfs-shared`` file holds
    one system and serves any team size (``n_robots`` null)."""
    controller = {"frame": frame, "systems": [fuzzy.fis_to_dict(g, frame) for g in genes]}
    return save_controller(out, kind, None if kind == "gfs-shared" else len(genes), controller, metadata)
