"""The student: one network for every robot, on its own memory, trained to imitate the oracle.

CleanRL's shape: read top to bottom, the network, the data collection, the fit, the loop, the
file. Every choice is a field of :class:`~cable_mj.methods.student.config.StudentConfig`, with
the reason for its default.

The teacher is the oracle (:mod:`cable_mj.methods.oracle.planner`): it sees the true state and
each episode's physics, and its command for robot i is the label for robot i's memory at that
moment. The student sees only what robot i may know (:mod:`cable_mj.methods.memory`: its
own ``proprio`` observations and commands of the last periods, a clock, the fit of its own
motor), so it must infer the physics from its own past. Each iteration:

1. roll out episodes of the task's training draws (every team size of ``robots``), driven by the
   teacher with noise on its commands (DART, Laskey et al. 2017: the noise leads the team just
   off the plan, where the labels show how to get back), or, for a share ``1 - teacher_share``
   of them, by the student (DAgger, Ross et al. 2011); label every robot-period with the
   teacher's command there. The teacher's law here catches up with its plan in ``catch_up_s``
   from the plan's nearest point (``Oracle(catch_up_s=...)``), not within one period from the
   clock's, so its labels off the plan are a smooth function of the state;
2. add a sample of them to the data set (the oldest are dropped past ``max_samples``);
3. fit the network to the whole set (mean squared error on the command, Adam, annealed); the
   student is a running average of the fitted weights (``average_decay``), steadier than the last
   step's;
4. score the student on the validation episodes; the saved network is the best so far (more
   successes, then the earlier mean arrival).

Why DART and not DAgger by default: where the student drives, the team leaves the plan in
directions one robot cannot see (how the other reels share the tension), and the oracle's label
for robot i depends on them; fitted, those labels taught the student to hold worse (the
README's "A learner with memory" gives the measured runs).
"""

from __future__ import annotations

import dataclasses
import sys
import time
import typing

import numpy as np
import torch
from torch import nn
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn
from tqdm import tqdm

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.rollout import run_episodes, summarize
from cable_mj.envs.tasks import episode_draw, get_task, standard_episodes
from cable_mj.io.controller_files import git_commit, save_controller
from cable_mj.methods.memory import OBSERVATIONS, WINDOW, History, feature_count, team_policy
from cable_mj.methods.mlp import NumpyMLP
from cable_mj.methods.oracle.planner import Oracle
from cable_mj.methods.ppo.learner import mlp_weights
from cable_mj.methods.student.config import StudentConfig
from cable_mj.methods.student.controller import KIND

__all__ = ["StudentConfig"]


# -- the network ---------------------------------------------------------------------------------
def network(cfg: StudentConfig) -> nn.Sequential:
    """tanh MLP from the memory's features to the command (units of V_max from the hold)."""
    sizes = [feature_count(WINDOW), *cfg.hidden, 1]
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.Tanh()]
    return nn.Sequential(*layers[:-1])


# -- step 1: the episodes, labelled by the teacher -----------------------------------------------
def collect(cfg: StudentConfig, net: nn.Sequential, n_robots: int, teacher_share: float, rng) -> tuple:
    """One batch of ``cfg.episodes`` training episodes for ``n_robots`` robots: the features and
    the teacher's commands of a ``cfg.keep_share`` sample of their robot-periods, and the env-steps run."""
    params = cfg.params(n_robots)
    task = get_task(cfg.task)
    targets = task.sample_targets(params, cfg.episodes, rng)
    draw = episode_draw(task, params, cfg.episodes, seed=int(rng.integers(2**31)))
    student = NumpyMLP(mlp_weights(net), feature_count(WINDOW))
    teacher = Oracle(catch_up_s=cfg.catch_up_s)
    env = BatchEnv(params, cfg.episodes, frame="robot", observations=OBSERVATIONS)
    inputs = env.reset(targets, **draw.episode_kwargs())
    memory = History(params, cfg.episodes * n_robots)
    memory.start(slice(None), np.repeat(env.delay, n_robots))
    led = np.repeat(rng.random(cfg.episodes) < teacher_share, n_robots)  # the teacher drives these episodes
    hold, v_max = params.hold_voltage, params.max_voltage
    features, labels, steps = [], [], 0
    for _ in range(params.n_control_steps):
        live = np.repeat(env.running, n_robots)
        x = memory.observe(inputs.reshape(-1, inputs.shape[2]))
        label = (teacher(env).reshape(-1) - hold) / v_max
        own = np.clip(student(x), -(v_max + hold) / v_max, (v_max - hold) / v_max)
        command = np.where(led, label + cfg.command_noise * rng.normal(size=len(label)), own)
        keep = live & (rng.random(len(live)) < cfg.keep_share)
        features.append(x[keep])
        labels.append(label[keep].astype(np.float32))
        volts = np.clip(hold + v_max * command, -v_max, v_max)
        memory.command(volts)
        steps += int(env.running.sum())
        inputs, *_ = env.step(volts.reshape(-1, n_robots))
        if not env.running.any():
            break
    env.close()
    return np.concatenate(features), np.concatenate(labels), steps


# -- step 3: the fit -----------------------------------------------------------------------------
def fit(
    cfg: StudentConfig, net: nn.Sequential, average: AveragedModel, optimiser, x: np.ndarray, y: np.ndarray, generator
) -> float:
    """``cfg.epochs`` passes of mean squared error over the data set, each step also moving the
    weights' running ``average``; the last pass's mean loss."""
    xs, ys = torch.from_numpy(x), torch.from_numpy(y)
    for _ in range(cfg.epochs):
        order, total = torch.randperm(len(xs), generator=generator), 0.0
        for start in range(0, len(xs), cfg.minibatch_size):
            mb = order[start : start + cfg.minibatch_size]
            loss = ((net(xs[mb]).squeeze(-1) - ys[mb]) ** 2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            average.update_parameters(net)
            total += loss.item() * len(mb)
    return total / len(xs)


# -- step 4: validation --------------------------------------------------------------------------
def validate(cfg: StudentConfig, net: nn.Sequential) -> dict:
    """Strict successes and mean arrival on each team size's validation episodes of the task."""
    total, per_team = 0, {}
    for n in cfg.robots:
        params = cfg.params(n)
        targets, draw = standard_episodes(get_task(cfg.task), params, "validation", cfg.val_targets)
        summary = summarize(
            run_episodes(params, team_policy(mlp_weights(net), params, "student"), targets, **draw.episode_kwargs())
        )
        per_team[n] = {"successes": summary["successes"], "mean_arrival_s": summary["mean_arrival_s"]}
        total += summary["successes"]
    return {"successes": total, "of": cfg.val_targets * len(cfg.robots), "per_team": per_team}


def rank(val: dict) -> tuple:
    """Validation's order: more successes, then (a tie, as at 100 %) the earlier mean arrival."""
    arrivals = [team["mean_arrival_s"] for team in val["per_team"].values()]
    return val["successes"], -sum(np.inf if a is None else a for a in arrivals)


# -- the loop ------------------------------------------------------------------------------------
@dataclasses.dataclass
class Run:
    """A finished run: the best network, its validation, the curve and the budget."""

    best: dict
    curve: list
    env_steps: int
    wall_s: float
    cpu_s: float
    commit: str


def train(cfg: StudentConfig, progress: bool = True) -> Run:
    """``cfg.iterations`` iterations of the module docstring's loop."""
    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    net = network(cfg)
    average = AveragedModel(net, multi_avg_fn=get_ema_multi_avg_fn(cfg.average_decay))
    student = typing.cast(nn.Sequential, average.module)  # what is collected with, validated and saved
    optimiser = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    data_x = np.zeros((0, feature_count(WINDOW)), dtype=np.float32)
    data_y = np.zeros(0, dtype=np.float32)
    best: dict = {}
    curve, env_steps = [], 0
    bar = tqdm(range(cfg.iterations), disable=not progress, unit="it", desc=f"student {cfg.task}", file=sys.stderr)
    for i in bar:
        share = 1.0 if i == 0 else cfg.teacher_share * cfg.teacher_decay ** (i - 1)
        for n in cfg.robots:
            x, y, steps = collect(cfg, student, n, share, rng)
            data_x, data_y = (
                np.concatenate([data_x, x])[-cfg.max_samples :],
                np.concatenate([data_y, y])[-cfg.max_samples :],
            )
            env_steps += steps
        for group in optimiser.param_groups:  # annealed: the last fits settle the network, not shake it
            group["lr"] = cfg.lr * (1.0 - i / cfg.iterations)
        loss = fit(cfg, net, average, optimiser, data_x, data_y, generator)
        val = validate(cfg, student)
        point = {
            "iteration": i + 1,
            "env_steps": env_steps,
            "wall_s": round(time.perf_counter() - wall0, 1),
            "cpu_s": round(time.process_time() - cpu0, 1),
            "teacher_share": share,
            "samples": len(data_y),
            "loss": loss,
            "val_successes": val["successes"],
            "val_of": val["of"],
            "val_per_team": val["per_team"],
        }
        curve.append(point)
        if not best or rank(val) > rank(best["validation"]):
            best = {"weights": mlp_weights(student), "iteration": i + 1, "env_steps": env_steps, "validation": val}
        bar.set_postfix(val=f"{val['successes']}/{val['of']}", loss=f"{loss:.2e}")
    return Run(best, curve, env_steps, time.perf_counter() - wall0, time.process_time() - cpu0, git_commit())


def save_run(path, cfg: StudentConfig, run: Run, command: str | None) -> None:
    """The best network in the controller schema (``n_robots`` null: it serves any team)."""
    meta = {
        "robots": cfg.robots,
        "task": cfg.task,
        "seed": cfg.seed,
        "observations": OBSERVATIONS,
        "hyperparameters": cfg.to_dict(),
        "picked_iteration": run.best["iteration"],
        "picked_env_steps": run.best["env_steps"],
        "validation": run.best["validation"],
        "env_steps": run.env_steps,
        "training_wall_s": round(run.wall_s, 1),
        "training_cpu_s": round(run.cpu_s, 1),
        "learning_curve": run.curve,
        "command": command,
        "commit": run.commit,
    }
    controller = {"frame": "robot", "observations": OBSERVATIONS, "systems": [run.best["weights"]]}
    save_controller(path, KIND, None, controller, meta)
