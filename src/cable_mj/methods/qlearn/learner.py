"""Independent tabular Q-learners distilled into one small network per robot (paper §4.2).

Read top to bottom: hyperparameters, how inputs become table rows, the Eqn 4 update, the
training loop (many episodes side by side on the twin), checkpoints, distillation into a
4-30-1 tanh network, the two deployable controllers and the controller file (the CLI is in
:mod:`cable_mj.commands.train`).

Each robot i keeps its own table ``Q_i[s, a]`` over its own discretised inputs (docs/protocol.md)
(``scaled_inputs``) and a handful of voltage levels; it never sees another robot's inputs or
actions. All robots get the same reward: Eqn 3, ``R_t = |r_BT(t)| - |r_BT(t+1)|`` per control
step, the progress the object made toward the target; ``outside_weight > 0`` subtracts the
share of the period spent outside the 2 cm radius times ``outside_weight / K``
(:func:`cable_mj.methods.objective.step_reward`: the GA's outside term, spread over the periods). It is
off by default because it did not pay (see ``QConfig.outside_weight``). A broken cable ends the episode:
that transition gets ``-break_penalty`` and no bootstrap. The 20 s time limit is not a terminal
state (time is not an input), so the last transition of an episode still bootstraps.

What shaped the choices below: the object on its cables is an undamped 27 Hz (N=3) to 35 Hz
(N=5) oscillator, controlled at 50 Hz. Every jump in a reel's voltage kicks it, the kicks add
up, and the velocity the robots sample is mostly this ringing. Training therefore explores
gently (a neighbouring level, and at most one level per control period), and the tables see
velocity only as fast / slow. The greedy tables end up bang-bang with a +-3 mm dead band; the
network fitted to them is a smooth, much gentler law, which is why it holds the object better
than the table it came from.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numba
import numpy as np

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.observations import FRAMES
from cable_mj.envs.policy import DecentralisedPolicy, NetworkForm
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import EpisodeDraw, get_task, standard_episodes
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import git_commit, load_controller, save_controller, systems
from cable_mj.io.outputs import path_of, show
from cable_mj.io.readers import read_npz
from cable_mj.methods import training
from cable_mj.methods.objective import outside_share, step_reward
from cable_mj.methods.qlearn.config import QConfig
from cable_mj.physics import kernels
from cable_mj.physics.params import CableParams
from cable_mj.physics.twin import kernel_threads

KIND = "qlearn"


# -- inputs -> table rows ----------------------------------------------------------------------
def bin_edges(cfg: QConfig, params: CableParams) -> list[np.ndarray]:
    """Inner bin edges per input in scaled units ([-1, 1] is covered: inputs are clipped)."""
    raw = (cfg.rho_edges_m, cfg.phi_edges_rad, cfg.vel_edges_ms, cfg.vel_edges_ms)
    scales = (params.rho_scale, params.phi_scale, params.velocity_scale, params.velocity_scale)
    out = []
    for edges, scale in zip(raw, scales):
        half = np.asarray(edges, dtype=float) / scale
        half = half[half < 1.0]
        out.append(np.concatenate([-half[::-1], half]))
    return out


def n_states(edges: list[np.ndarray]) -> int:
    return int(np.prod([len(e) + 1 for e in edges]))


def state_index(inputs: np.ndarray, edges: list[np.ndarray]) -> np.ndarray:
    """(..., 4) scaled inputs -> (...,) row of the table (mixed radix over the four bins)."""
    inputs = np.asarray(inputs, dtype=np.float64)
    out = np.empty(inputs.shape[:-1], dtype=np.int64)
    flat = np.ascontiguousarray(inputs.reshape(-1, inputs.shape[-1]))
    _table_rows(flat, np.concatenate(edges), np.array([len(e) for e in edges]), out.reshape(-1))
    return out


@numba.njit(cache=True)
def _table_rows(inputs, edges, sizes, out):
    """The table row of each input row (R, 4), ``edges`` the inputs' sorted bin edges one after
    another (``sizes`` each): input k's bin is the number of its edges <= x (``np.searchsorted``,
    side="right"; NaN sorts last), the bins a mixed-radix number, input 0 the most significant."""
    for r in range(inputs.shape[0]):
        index, first = 0, 0
        for k in range(len(sizes)):
            x, count = inputs[r, k], 0
            for e in range(first, first + sizes[k]):
                count += not x < edges[e]
            index = index * (sizes[k] + 1) + count
            first += sizes[k]
        out[r] = index


def volt_levels(cfg: QConfig, params: CableParams) -> np.ndarray:
    return np.clip(params.hold_voltage + np.asarray(cfg.volt_offsets), -params.max_voltage, params.max_voltage)


def greedy(q: np.ndarray, s: np.ndarray, order: np.ndarray) -> np.ndarray:
    """(M, N) greedy level of each robot i in row ``s[m, i]`` of its own table ``q[i]`` (N, S, A):
    the argmax, ties going to the level nearest the hold voltage (``order``), so a state never
    tried holds still instead of reeling at -12 V."""
    out = np.empty(s.shape, dtype=np.int64)
    _greedy(q, s, order, out)
    return out


@numba.njit(cache=True)
def _greedy(q, s, order, out):
    """:func:`greedy` with np.argmax's rule over ``q[i, s[m, i], order]``: the first maximum, a
    NaN counting as one."""
    for m in range(s.shape[0]):
        for i in range(s.shape[1]):
            row = q[i, s[m, i]]
            best = order[0]
            value = row[best]
            for k in range(1, len(order)):
                v = row[order[k]]
                if value == value and (v > value or v != v):
                    best, value = order[k], v
            out[m, i] = best


def hold_first(cfg: QConfig) -> np.ndarray:
    return np.argsort(np.abs(np.asarray(cfg.volt_offsets)), kind="stable")


# -- Eqn 4 -------------------------------------------------------------------------------------
@numba.njit(cache=True)
def q_update(q, visits, input_sum, s, a, r, s_next, inputs, terminal, live, alpha, beta, gamma):
    """Eqn 4 for every live transition of one batch step, one after another: row b = 0..B-1,
    each robot's own table. Duplicate (s, a) in a batch are therefore applied in sequence,
    exactly as if the episodes had run one after another. ``beta`` is used for negative TD
    errors (``beta == alpha`` is plain Eqn 4). Also counts visits and sums the inputs that fell
    in each state, for distillation."""
    n_batch, n_robots = s.shape
    for b in range(n_batch):
        if not live[b]:
            continue
        for i in range(n_robots):
            target = r[b]
            if not terminal[b]:
                target += gamma * np.max(q[i, s_next[b, i]])
            old = q[i, s[b, i], a[b, i]]
            rate = alpha if target >= old else beta
            q[i, s[b, i], a[b, i]] = (1.0 - rate) * old + rate * target
            visits[i, s[b, i], a[b, i]] += 1
            for k in range(4):
                input_sum[i, s[b, i], k] += inputs[b, i, k]


# -- training ----------------------------------------------------------------------------------
@dataclasses.dataclass
class Tables:
    """Everything a run learns, plus where it stands: the checkpoint's content."""

    q: np.ndarray  # (N, S, A) Q-values
    visits: np.ndarray  # (N, S, A) update counts
    input_sum: np.ndarray  # (N, S, 4) sum of the scaled inputs seen in each state
    rng: np.random.Generator
    episode: int = 0  # episodes completed
    wall_s: float = 0.0  # training time so far
    cpu_s: float = 0.0  # process CPU time so far
    curve: dict = dataclasses.field(default_factory=lambda: {name: np.zeros(0) for name in CURVE})
    block: dict = dataclasses.field(default_factory=lambda: dict.fromkeys(BLOCK, 0.0))  # the curve's open block

    @classmethod
    def empty(cls, cfg: QConfig, params: CableParams) -> Tables:
        s, a, n = n_states(bin_edges(cfg, params)), len(cfg.volt_offsets), params.n_robots
        return cls(
            np.zeros((n, s, a)), np.zeros((n, s, a), np.int64), np.zeros((n, s, 4)), np.random.default_rng(cfg.seed)
        )

    def coverage(self) -> float:
        """Fraction of table rows visited at least once, averaged over robots."""
        return float((self.visits.sum(-1) > 0).mean())


def epsilon(cfg: QConfig, episode: int) -> float:
    frac = min(1.0, episode / max(1.0, cfg.eps_decay * cfg.episodes))
    return cfg.eps_start + frac * (cfg.eps_end - cfg.eps_start)


def exploration(rng: np.random.Generator, eps: float, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """:func:`behaviour`'s two draws per robot and period, in this order: whether it explores (a
    uniform below ``eps``), then the side it explores to (``rng.choice([-1, 1])``'s draw)."""
    return rng.random(shape) < eps, rng.integers(0, 2, size=shape)


@numba.njit(cache=True)
def behaviour(q, s, order, explores, sides, n_levels, slew, previous, out):
    """Into ``out`` (B, N): the levels the robots take in states ``s``: the :func:`greedy` level,
    then local epsilon-greedy (where ``explores``, the level next to it on the side ``sides``
    says; :func:`exploration`), then at most ``slew`` levels from ``previous`` (< 0: no limit).
    Uniform random levels switch +-12 V every 20 ms, which rings the undamped object at m/s
    within seconds and drowns Eqn 3's mm-sized rewards; a neighbour level rings it far less."""
    _greedy(q, s, order, out)
    for m in range(s.shape[0]):
        for i in range(s.shape[1]):
            a = min(max(out[m, i] + (2 * sides[m, i] - 1 if explores[m, i] else 0), 0), n_levels - 1)
            if slew >= 0:
                a = min(max(a, previous[m, i] - slew), previous[m, i] + slew)
            out[m, i] = a


#: The reward, compiled for the training loop (objective.py itself stays free of numba).
_step_reward = numba.njit(step_reward)

#: Control periods per call of :func:`_learn_periods`: the exploration and noise draws of one call are
#: held in memory (100 periods of a 4096-episode batch of 5 robots: 66 MB of noise).
PERIODS_PER_CALL = 100


def run_batch(
    cfg: QConfig,
    params: CableParams,
    tables: Tables,
    env: BatchEnv,
    targets: np.ndarray,
    eps: float,
    episode_kwargs: dict | None = None,
) -> np.ndarray:
    """One batch of episodes from home on ``env`` (a twin :class:`BatchEnv` with one row per
    target, ``cfg.frame`` inputs; ``episode_kwargs``: the rows' physics, delay and noise for its
    reset), learning at every control step (behaviour: local epsilon-greedy, then the slew
    limit); returns each episode's return (the reward summed, undiscounted).

    The periods run inside one compiled loop (:func:`_learn_periods`), a call per
    ``PERIODS_PER_CALL``, on the draws :func:`exploration` and the env's sensor noise would take
    period by period, in the same order: the same tables as a Python loop over ``env.step``."""
    edges, levels, order = bin_edges(cfg, params), volt_levels(cfg, params), hold_first(cfg)
    beta = cfg.beta if cfg.variant == "hysteretic" else cfg.alpha
    n, batch = params.n_robots, len(targets)
    x = env.reset(targets, **(episode_kwargs or {}))
    view = env.kernel_view()
    s, live, returns = state_index(x, edges), np.ones(batch, bool), np.zeros(batch)
    previous = np.full((batch, n), order[0])
    constants = (np.concatenate(edges), np.array([len(e) for e in edges]), order, levels)
    rates = (-1 if cfg.slew is None else cfg.slew, cfg.alpha, beta, cfg.gamma, cfg.break_penalty, cfg.outside_weight)
    for first in range(0, params.n_control_steps, PERIODS_PER_CALL):
        count = min(PERIODS_PER_CALL, params.n_control_steps - first)
        explores, sides = np.empty((count, batch, n), bool), np.empty((count, batch, n), np.int64)
        for k in range(count):  # period by period: the order a Python loop would draw them in
            explores[k], sides[k] = exploration(tables.rng, eps, (batch, n))
        noise = env.noise_draws(count)
        with kernel_threads(batch, env.backend.threads):
            episode, draws = (x, s, previous, live, returns), (env.noise, noise, explores, sides)
            _learn_periods(view, episode, draws, (tables.q, tables.visits, tables.input_sum), constants, rates)
    return returns


@numba.njit(cache=False)
def _learn_periods(view, episode, draws, learned, constants, rates):
    """``len(explores)`` control periods of :func:`run_batch`'s loop, in place: behaviour (on
    these ``explores`` and ``sides``), the period (:func:`kernels.period`, its sensor noise from
    ``noise`` (periods, B, N, 4); (periods, 0, N, 4) for none), the reward, Eqn 4. ``x``, ``s`` and
    ``previous`` are the inputs, table rows and levels the next period starts from. Not cached
    (numba's cache would miss an edit to :mod:`~cable_mj.physics.kernels`); it compiles in a
    few seconds on first use."""
    system, state, control, settings = view
    x, s, previous, live, returns = episode
    noise_std, noise, explores, sides = draws
    q, visits, input_sum = learned
    edges, sizes, order, levels = constants
    slew, alpha, beta, gamma, break_penalty, outside_weight = rates
    batch, n = s.shape
    a, volts = np.empty((batch, n), np.int64), np.empty((batch, n))
    x_next, s_next = np.empty_like(x), np.empty((batch, n), np.int64)
    progress, broken, inside, r = np.empty(batch), np.empty(batch, np.bool_), np.empty(batch), np.empty(batch)
    periods = settings[1]
    for k in range(len(explores)):
        behaviour(q, s, order, explores[k], sides[k], len(levels), slew, previous, a)
        for b in range(batch):
            for i in range(n):
                volts[b, i] = levels[a[b, i]]
                previous[b, i] = a[b, i]
        kernels.period(system, state, control, settings, volts, noise_std, noise[k], x_next, progress, broken, inside)
        _table_rows(x_next.reshape(batch * n, 4), edges, sizes, s_next.reshape(batch * n))
        for b in range(batch):
            r[b] = -break_penalty if broken[b] else _step_reward(progress[b], inside[b], outside_weight, periods)
        q_update(q, visits, input_sum, s, a, r, s_next, x, broken, live, alpha, beta, gamma)
        for b in range(batch):
            returns[b] += r[b] if live[b] else 0.0
            live[b] = live[b] and not broken[b]
            for i in range(n):  # loops, not slice copies: those take numba seconds to compile
                s[b, i] = s_next[b, i]
                for j in range(4):
                    x[b, i, j] = x_next[b, i, j]


def _reset_rows(draw: EpisodeDraw, rows: np.ndarray, rng: np.random.Generator) -> dict:
    """``env.reset`` keywords for training scenarios ``rows`` of the task's draw (the sensor
    noise seeded from the run's generator, so a run with noise is reproducible too)."""
    kwargs: dict[str, object] = {}
    if draw.physics is not None:
        kwargs["physics"] = [draw.physics[r] for r in rows]
    if draw.delay is not None:
        kwargs["delay"] = draw.delay[rows]
    if draw.noise is not None:
        kwargs.update(noise=draw.noise[rows], seed=int(rng.integers(2**63)))
    return kwargs


#: The learning curve, one point per ``curve_every`` episodes: the training episodes of that
#: block (exploring: mean Eqn 2 cost, mean return, share of strict successes: its "size" is 1) and the greedy
#: tables on the validation episodes (strict successes, mean arrival s, mean Eqn 2 cost, mean
#: share of the episode outside the radius).
CURVE: tuple[str, ...] = (
    "train_eqn2",
    "train_return",
    "train_success_share",
    "validation_successes",
    "validation_arrival_s",
    "validation_eqn2",
    "validation_outside",
)
#: Running sums over the curve's open block of training episodes.
BLOCK: tuple[str, ...] = ("episodes", "eqn2", "return", "successes")


def curve_points(cfg: QConfig, episodes_closed: int) -> np.ndarray:
    """Episodes done at each curve point closed once ``episodes_closed`` episodes are in
    closed blocks: every ``curve_every``, and the end of the run."""
    return np.unique(
        np.r_[
            np.arange(cfg.curve_every, episodes_closed + 1, cfg.curve_every),
            [episodes_closed] if episodes_closed == cfg.episodes else [],
        ]
    ).astype(int)


def validation_episodes(cfg: QConfig, params: CableParams):
    return standard_episodes(get_task(cfg.task), params, "validation", cfg.validation)


def _validation_scores(params: CableParams, policy, validation) -> np.ndarray:
    """Strict successes, mean arrival (s), mean Eqn 2 cost and mean outside share of ``policy``."""
    targets, draw = validation
    ep = run_episodes(params, policy, targets, **draw.episode_kwargs())
    arrival = ep.arrival_time[np.isfinite(ep.arrival_time)]
    return np.array(
        [ep.success.sum(), arrival.mean() if len(arrival) else np.nan, ep.cost.mean(), outside_share(ep, params).mean()]
    )


def _close_block(cfg: QConfig, params: CableParams, tables: Tables, validation) -> None:
    """Add the open block's point to the learning curve: its training episodes' means and the
    greedy tables (every visited state; unvisited ones hold) on the validation episodes."""
    b = tables.block
    tables_policy = DecentralisedPolicy(
        [
            TableController(a, bin_edges(cfg, params), volt_levels(cfg, params), params.hold_voltage)
            for a in greedy_table(cfg, tables, 1)
        ],
        frame=cfg.frame,
    )
    train = [b["eqn2"] / b["episodes"], b["return"] / b["episodes"], b["successes"] / b["episodes"]]
    values = dict(zip(CURVE, [*train, *_validation_scores(params, tables_policy, validation)]))
    tables.curve = {name: np.r_[tables.curve[name], values[name]] for name in CURVE}
    tables.block = dict.fromkeys(BLOCK, 0.0)


def train(
    params: CableParams, cfg: QConfig, checkpoint: Path | None = None, resume: bool = False, progress: bool = True
) -> Tables:
    """Run ``cfg.episodes`` episodes in batches, checkpointing, with a point of the learning
    curve every ``curve_every`` episodes; ``resume`` continues a checkpoint and ends exactly
    where an uninterrupted run with the same seed would."""
    from tqdm import tqdm

    targets, draw = standard_episodes(get_task(cfg.task), params, "train", cfg.scenarios)
    validation = validation_episodes(cfg, params)
    tables = load_checkpoint(checkpoint, cfg, params) if resume else Tables.empty(cfg, params)
    bar = tqdm(
        total=cfg.episodes,
        initial=tables.episode,
        disable=not progress,
        unit="ep",
        desc=f"qlearn N={params.n_robots} {cfg.task} {cfg.variant}",
    )
    batches, envs = 0, dict[int, BatchEnv]()
    while tables.episode < cfg.episodes:
        start, cpu = time.perf_counter(), time.process_time()
        count = min(cfg.batch, cfg.episodes - tables.episode, cfg.curve_every - tables.episode % cfg.curve_every)
        eps = epsilon(cfg, tables.episode)
        rows = (tables.episode + np.arange(count)) % cfg.scenarios
        env = envs.setdefault(count, BatchEnv(params, count, frame=cfg.frame))
        returns = run_batch(cfg, params, tables, env, targets[rows], eps, _reset_rows(draw, rows, tables.rng))
        done, b = env.episodes(), tables.block
        tables.block = {
            "episodes": b["episodes"] + count,
            "eqn2": b["eqn2"] + done.cost.sum(),
            "return": b["return"] + returns.sum(),
            "successes": b["successes"] + done.success.sum(),
        }
        tables.episode += count
        if tables.episode % cfg.curve_every == 0 or tables.episode >= cfg.episodes:
            _close_block(cfg, params, tables, validation)
        tables.wall_s += time.perf_counter() - start
        tables.cpu_s += time.process_time() - cpu
        batches += 1
        if checkpoint is not None and (batches % cfg.checkpoint_every == 0 or tables.episode >= cfg.episodes):
            save_checkpoint(checkpoint, cfg, params, tables)
        bar.update(count)
        held = tables.curve["validation_successes"]
        bar.set_postfix(
            ret_cm=f"{100 * returns.mean():.1f}",
            eps=f"{eps:.2f}",
            cover=f"{tables.coverage():.2f}",
            val_ok=int(held[-1]) if len(held) else "-",
        )
    bar.close()
    return tables


def learning_curve(cfg: QConfig, tables: Tables) -> dict:
    """The run's learning curve for the controller's metadata (x: episodes done at each point)."""
    return training.learning_curve(
        "episodes", curve_points(cfg, tables.episode), {"train": 1, "validation": cfg.validation}, **tables.curve
    )


# -- checkpoints -------------------------------------------------------------------------------
_ARRAYS = ("q", "visits", "input_sum") + tuple(f"curve_{name}" for name in CURVE)


def _checkpoint_config(cfg: QConfig, params: CableParams) -> dict:
    return {**cfg.to_dict(), "params": training.params_record(params)}


def save_checkpoint(out, cfg: QConfig, params: CableParams, tables: Tables) -> None:
    """Tables, RNG state and episode counter in one npz, written atomically."""
    progress = {
        "rng": tables.rng.bit_generator.state,
        "episode": tables.episode,
        "wall_s": tables.wall_s,
        "cpu_s": tables.cpu_s,
        "block": {k: float(v) for k, v in tables.block.items()},
    }
    arrays = {
        "q": tables.q,
        "visits": tables.visits,
        "input_sum": tables.input_sum,
        **{f"curve_{name}": values for name, values in tables.curve.items()},
    }
    training.save_checkpoint(out, _checkpoint_config(cfg, params), arrays, progress)


def load_checkpoint(path, cfg: QConfig, params: CableParams) -> Tables:
    """The checkpoint of a run with this exact configuration, or a one-line error."""
    arrays, progress = training.load_checkpoint(path, _checkpoint_config(cfg, params), _ARRAYS)
    path = path_of(path)
    shape = Tables.empty(cfg, params).q.shape
    training.check_array(path, "q", arrays["q"], shape)
    training.check_array(path, "visits", arrays["visits"], shape, kind="i")
    training.check_array(path, "input_sum", arrays["input_sum"], shape[:2] + (4,))
    rng = np.random.default_rng()
    try:
        rng.bit_generator.state = progress["rng"]
        episode, wall_s, cpu_s = int(progress["episode"]), float(progress["wall_s"]), float(progress["cpu_s"])
        block = {k: float(progress["block"][k]) for k in BLOCK}
    except (KeyError, TypeError, ValueError):
        raise CableMJError(f"checkpoint {path}: its progress record is incomplete") from None
    if not 0 < episode <= cfg.episodes:
        raise CableMJError(f"checkpoint {path}: episode {episode} is not in 1..{cfg.episodes}")
    points = len(curve_points(cfg, episode - int(block["episodes"])))
    curve = {
        name: training.check_array(path, f"curve_{name}", arrays[f"curve_{name}"], (points,), allow_nan=True)
        for name in CURVE
    }
    return Tables(arrays["q"], arrays["visits"], arrays["input_sum"], rng, episode, wall_s, cpu_s, curve, block)


# -- distillation ------------------------------------------------------------------------------
def greedy_table(cfg: QConfig, tables: Tables, min_visits: int | None = None) -> np.ndarray:
    """(N, S) greedy action per state, -1 where the state had fewer than ``min_visits`` visits
    (default ``cfg.min_visits``: the distillation's threshold)."""
    n, states = tables.q.shape[:2]
    actions = greedy(tables.q, np.repeat(np.arange(states)[:, None], n, axis=1), hold_first(cfg)).T
    return np.where(tables.visits.sum(-1) >= (cfg.min_visits if min_visits is None else min_visits), actions, -1)


def dataset(cfg: QConfig, params: CableParams, tables: Tables, robot: int) -> tuple[np.ndarray, np.ndarray]:
    """Robot ``robot``'s (inputs, volts / V_max) pairs: one per well-visited state. The input is
    the mean of the inputs that actually fell in the state, not the bin centre: the outer bins
    are wide and their visits bunch up near the inner edge."""
    actions = greedy_table(cfg, tables)[robot]
    rows = np.flatnonzero(actions >= 0)
    counts = tables.visits[robot, rows].sum(-1)
    x = tables.input_sum[robot, rows] / counts[:, None]
    y = volt_levels(cfg, params)[actions[rows]] / params.max_voltage
    return x, y


def fit_network(cfg: QConfig, x: np.ndarray, y: np.ndarray, seed: int) -> tuple[dict, dict]:
    """A 4-``hidden``-1 tanh network fitted by full-batch Adam to MSE on volts / V_max, keeping
    the weights with the lowest error on a held-out split. Returns (weights, fit report)."""
    import torch

    if len(x) < 2:
        raise CableMJError(
            f"only {len(x)} state(s) visited {cfg.min_visits} times: too few to fit a network; train longer"
        )
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    perm = np.random.default_rng(seed).permutation(len(x))
    n_val = max(1, int(round(cfg.val_fraction * len(x))))
    val, fit = perm[:n_val], perm[n_val:]
    xt, yt = torch.tensor(x, dtype=torch.float32), torch.tensor(y, dtype=torch.float32)[:, None]
    (x_fit, y_fit), (x_val, y_val) = (xt[fit], yt[fit]), (xt[val], yt[val])  # split once, not every epoch
    net = torch.nn.Sequential(torch.nn.Linear(4, cfg.hidden), torch.nn.Tanh(), torch.nn.Linear(cfg.hidden, 1))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)

    def loss_on(inputs, targets):
        return torch.mean((net(inputs) - targets) ** 2)

    best, best_state, since = math.inf, None, 0
    for epoch in range(cfg.max_epochs):  # noqa: B007 (the epochs run are reported below)
        opt.zero_grad()
        loss = loss_on(x_fit, y_fit)
        loss.backward()
        opt.step()
        with torch.no_grad():
            val_loss = float(loss_on(x_val, y_val))
        if val_loss < best:
            best, best_state, since = val_loss, [p.detach().clone() for p in net.parameters()], 0
        elif (since := since + 1) >= cfg.patience:
            break
    assert best_state is not None  # the first epoch always improves on infinity
    w1, b1, w2, b2 = (p.numpy().astype(float) for p in best_state)
    weights = {"w1": w1.T.tolist(), "b1": b1.tolist(), "w2": w2[0].tolist(), "b2": float(b2[0])}
    return weights, {"samples": len(x), "val_mse": best, "epochs": epoch + 1}


class NetworkController:
    """The deployed controller: ``V = V_max * (tanh(x W1 + b1) . w2 + b2)``, in numpy."""

    def __init__(self, weights: dict, max_voltage: float):
        self.w1 = np.asarray(weights["w1"], dtype=float)  # (4, H)
        self.b1 = np.asarray(weights["b1"], dtype=float)  # (H,)
        self.w2 = np.asarray(weights["w2"], dtype=float)  # (H,)
        self.b2 = float(weights["b2"])
        self.v_max = max_voltage
        if self.w1.shape != (4, len(self.b1)) or self.w2.shape != self.b1.shape:
            raise ValueError(
                f"network shapes w1 {self.w1.shape}, b1 {self.b1.shape}, w2 {self.w2.shape} do not fit 4-H-1"
            )

    def act(self, inputs: np.ndarray) -> np.ndarray:
        out = self.v_max * (np.tanh(inputs @ self.w1 + self.b1) @ self.w2 + self.b2)
        return np.clip(out, -self.v_max, self.v_max)

    def network_form(self) -> NetworkForm:
        output = (self.w2[:, None], np.array([self.b2]))
        return NetworkForm(((self.w1, self.b1), output), 0.0, self.v_max, self.v_max)


class TableController:
    """The greedy Q-table itself; states visited fewer than ``min_visits`` times (action -1)
    hold still."""

    def __init__(self, actions: np.ndarray, edges: list[np.ndarray], levels: np.ndarray, hold: float):
        self.volts = np.where(actions >= 0, levels[np.maximum(actions, 0)], hold)
        self.edges = edges

    def act(self, inputs: np.ndarray) -> np.ndarray:
        return self.volts[state_index(inputs, self.edges)]


def distil(cfg: QConfig, params: CableParams, tables: Tables) -> tuple[list[dict], list[dict]]:
    """One network per robot from its greedy table: (weights, fit reports)."""
    fits = [fit_network(cfg, *dataset(cfg, params, tables, i), seed=cfg.seed + i) for i in range(params.n_robots)]
    return [w for w, _ in fits], [r for _, r in fits]


# -- files -------------------------------------------------------------------------------------
def save_run(
    out,
    cfg: QConfig,
    params: CableParams,
    tables: Tables,
    weights: list[dict],
    reports: list[dict],
    command: str | None = None,
):
    """One controller file: the networks, and the greedy tables they were distilled from
    (``greedy_tables``, one row of actions per robot, -1 for a state visited too rarely), with
    the learning curve and the networks' own validation score in the metadata."""
    network = DecentralisedPolicy([NetworkController(w, params.max_voltage) for w in weights], frame=cfg.frame)
    successes, arrival, cost, _ = _validation_scores(params, network, validation_episodes(cfg, params))
    result = {
        "episodes": tables.episode,
        "dataset_size": [r["samples"] for r in reports],
        "fit": reports,
        "validation_successes": f"{int(successes)}/{cfg.validation}",
        "validation_arrival_s": None if np.isnan(arrival) else round(float(arrival), 4),
        "validation_cost": round(float(cost), 6),
    }
    meta = training.training_metadata(
        KIND,
        cfg.to_dict(),
        params,
        commit=git_commit(),
        train_scenarios=cfg.scenarios,
        wall_s=tables.wall_s,
        cpu_s=tables.cpu_s,
        result=result,
        curve=learning_curve(cfg, tables),
        task=cfg.task,
    )
    meta["command"] = command
    controller = {"frame": cfg.frame, "systems": weights, "greedy_tables": greedy_table(cfg, tables).tolist()}
    return save_controller(out, KIND, params.n_robots, controller, meta)


def _networks(path, doc: dict, params: CableParams) -> list[NetworkController]:
    controllers = []
    for i, w in enumerate(systems(path, doc, params.n_robots)):
        try:
            net = NetworkController(w, params.max_voltage)
        except (KeyError, TypeError, ValueError) as err:
            raise CableMJError(f"{show(path)}: network {i} is malformed ({' '.join(str(err).split())})") from None
        if not all(np.all(np.isfinite(a)) for a in (net.w1, net.b1, net.w2, net.b2)):
            raise CableMJError(f"{show(path)}: network {i} has NaN or infinite weights")
        controllers.append(net)
    return controllers


def _frame(path, doc: dict) -> str:
    frame = doc["controller"].get("frame")
    if not isinstance(frame, str) or frame not in FRAMES:
        raise CableMJError(f"{show(path)}: input frame {frame!r} is not one of {FRAMES}")
    return frame


def policy_from_file(path, params: CableParams) -> DecentralisedPolicy:
    """The network policy (method registry entry), every weight checked."""
    doc = load_controller(path, KIND, params.n_robots)
    return DecentralisedPolicy(_networks(path, doc, params), frame=_frame(path, doc), name=f"qlearn{params.n_robots}")


def _hyperparameters(path, settings) -> QConfig:
    try:
        return QConfig(**settings)
    except (TypeError, CableMJError) as err:
        raise CableMJError(f"{show(path)}: its Q-learning settings are invalid ({err})") from None


def _tables_v1(path: Path, doc: dict) -> tuple[np.ndarray, QConfig]:
    """A version-1 file's tables, from the ``.table.npz`` beside it; the pair must agree."""
    table = path.with_suffix(".table.npz")
    data = read_npz(table, "greedy table file", ("actions", "config"))
    try:
        settings = json.loads(str(data["config"]))
    except ValueError:
        raise CableMJError(f"greedy table file {show(table)} has an unreadable config") from None
    if settings != doc.get("metadata", {}).get("hyperparameters"):
        raise CableMJError(
            f"greedy table file {show(table)} does not belong to {show(path)} (their settings "
            "differ: they come from two runs)"
        )
    return data["actions"], _hyperparameters(table, settings)


def table_policy_from_file(path, params: CableParams) -> DecentralisedPolicy:
    """The greedy Q-tables a controller file was distilled from, every action checked."""
    path = Path(path)
    doc = load_controller(path, KIND, params.n_robots)
    if doc["schema_version"] == 1:
        actions, cfg = _tables_v1(path, doc)
    else:
        meta = doc.get("metadata", {})
        cfg = _hyperparameters(path, meta.get("config") if isinstance(meta, dict) else None)
        actions = doc["controller"].get("greedy_tables")
    edges, levels = bin_edges(cfg, params), volt_levels(cfg, params)
    try:
        actions = np.array(actions, dtype=np.int64)
    except (TypeError, ValueError, OverflowError):
        raise CableMJError(f"{show(path)}: greedy tables must be lists of integer actions") from None
    shape = (params.n_robots, n_states(edges))
    if actions.shape != shape:
        raise CableMJError(
            f"{show(path)}: greedy tables have shape {actions.shape}, expected {shape} "
            f"({params.n_robots} robots x {shape[1]} states)"
        )
    if actions.min() < -1 or actions.max() >= len(levels):
        raise CableMJError(
            f"{show(path)}: greedy table actions must lie in -1..{len(levels) - 1}, found "
            f"{actions.min()}..{actions.max()}"
        )
    controllers = [TableController(a, edges, levels, params.hold_voltage) for a in actions]
    return DecentralisedPolicy(controllers, frame=cfg.frame, name=f"qlearn{params.n_robots}-table")
