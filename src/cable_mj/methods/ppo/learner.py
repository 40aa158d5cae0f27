"""IPPO: one Gaussian policy shared by every robot, trained by PPO on the batched twin.

CleanRL's shape (``ppo_continuous_action.py``): read top to bottom, the configuration, the
network, the training loop (collect a rollout on the vector env, GAE, clipped-surrogate epochs),
checkpoints, and the deployed controller and its file. Every choice is a field of
:class:`PPOConfig`, with the reason for its default; every field is a command-line option.

Each robot is an agent that sees only its own robot-frame inputs (row i of the vector env's
observation: the paper's four, or ``proprio``'s seven) and sets its own voltage; with ``memory
"history"`` it reads instead its own memory of them (:mod:`cable_mj.methods.memory`: its last
observations and commands, a clock, a fit of its own motor), kept per robot and cleared as its
episode starts, which is what lets it tell a heavy object or a fast motor from the paper's. All
agents run the same network (parameter sharing: robot-frame inputs are the same for every robot
in the same relative situation, which is what lets one network serve a whole team, or any team). Independent PPO (de Witt et al.
2020): each agent's critic sees that agent's inputs only, and estimates the team's return. With
``critic "privileged"`` the critic also reads its episode's physics as drawn (mass, motor speed,
stiffness, delay, noise: an asymmetric actor-critic, Pinto et al. 2018), which only training
sees: the actor, the network that is deployed, still reads only its own inputs.

The reward is the team's Eqn 3 progress (how much nearer the target the object came in one
control period), in cm. Discounted, Eqn 3 telescopes into minus a discounted average of the
distance to the target, so maximising it is Eqn 2 (the integral of the distance) over the
critic's horizon: arrive fast, then stay. Besides PPO's losses the actor pays for its own
chatter (CAPS' temporal smoothness term, Mysore et al. 2021): the mean |change| of its command
between consecutive periods of an episode. A broken cable ends an episode with a penalty; the
20 s time limit is not a terminal state (time is not an input; the memory's clock stops at 8 s),
so truncated episodes bootstrap from the critic's value of their last observation.

Train with ``cable-mj train ppo --robots 3 --out controllers/ppo3.json`` (``--robots 3 4 5 6 8``
trains one network on several team sizes: a controller for any team). Evaluate a saved file
with :func:`policy_from_file` and :func:`cable_mj.envs.rollout.run_episodes`.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from cable_mj.envs.gymnasium import CableVectorEnv
from cable_mj.envs.rollout import run_episodes, summarize
from cable_mj.envs.tasks import get_task, standard_episodes
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import git_commit, save_controller
from cable_mj.io.outputs import show
from cable_mj.methods import training
from cable_mj.methods.memory import MID_SPEED, History
from cable_mj.methods.ppo.actor import KIND, team_policy
from cable_mj.methods.ppo.config import PPOConfig
from cable_mj.physics import kernels
from cable_mj.physics.params import CableParams

__all__ = ["PPOConfig"]  # re-exported: the config lives torch-free in cable_mj.methods.ppo.config


# -- the network ---------------------------------------------------------------------------------
def _mlp(sizes: list[int], out_std: float) -> nn.Sequential:
    """tanh MLP with orthogonal init (CleanRL's ``layer_init``); a small last layer starts the
    actor at the hold voltage, i.e. still."""
    layers: list[nn.Module] = []
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        linear = nn.Linear(a, b)
        last = k == len(sizes) - 2
        nn.init.orthogonal_(linear.weight, out_std if last else np.sqrt(2))
        nn.init.zeros_(linear.bias)
        layers += [linear] if last else [linear, nn.Tanh()]
    return nn.Sequential(*layers)


class Agent(nn.Module):
    """One robot's actor (mean command in units of the voltage limit, offset from the hold
    voltage) and critic, on its own inputs (its observation set's, or its memory's)."""

    def __init__(self, cfg: PPOConfig):
        super().__init__()
        width = cfg.inputs
        self.actor = _mlp([width, *cfg.hidden, 1], 0.01)
        self.critic = _mlp([width + cfg.critic_extra, *cfg.hidden, 1], 1.0)
        self.log_std = nn.Parameter(torch.full((1,), cfg.init_log_std))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x).squeeze(-1)

    def mean(self, x: torch.Tensor) -> torch.Tensor:
        return self.actor(x).squeeze(-1)

    def act(self, x: torch.Tensor, action: torch.Tensor | None = None, critic_x: torch.Tensor | None = None):
        """A sampled (or the given) action on the actor's inputs ``x``, its log-probability and
        entropy, and the critic's value of ``critic_x`` (default: ``x``)."""
        mean = self.mean(x)
        dist = torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.value(x if critic_x is None else critic_x)


# -- training ------------------------------------------------------------------------------------
@dataclasses.dataclass
class Run:
    """Where a training run stands: the checkpoint's content besides the network and optimiser."""

    update: int = 0
    env_steps: int = 0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    curve: list = dataclasses.field(default_factory=list)
    commit: str = ""  # the code's commit when the run started (later commits may change ppo.py)
    best: dict = dataclasses.field(
        default_factory=dict
    )  # filled at the first validation: {"key": [...], "weights": ..., "update": ..., "validation": {...}}


#: The privileged critic's scale for an episode's physics
#: (:meth:`~cable_mj.envs.batch.BatchEnv.episode_physics`): mass and motor speed as log10 about the
#: ladder's middles (reach-random's 10 g - 0.5 kg and, with the memory's MID_SPEED, 0.1 - 2.5 m/s:
#: within +-0.85), the stiffness about the paper's, the delay and the noise in units of the ladder's
#: largest (reach-noisy's, reach-random's: 3 periods, 0.015).
MID_MASS, LADDER_DELAY, LADDER_NOISE = 0.07, 3.0, 0.015


def physics_inputs(physics: np.ndarray) -> np.ndarray:
    """(E, 5) episodes' physics as drawn, SI, on the privileged critic's O(1) scale."""
    mass, speed, stiffness, delay, noise = physics.T
    scaled = (
        kernels.log10(mass / MID_MASS),
        kernels.log10(speed / MID_SPEED),
        stiffness / CableParams().stiffness - 1.0,
        delay / LADDER_DELAY,
        noise / LADDER_NOISE,
    )
    return np.stack(scaled, axis=1).astype(np.float32)


def robot_rows(envs: np.ndarray, n_robots: int) -> np.ndarray:
    """The memory's rows (one per robot of each env, env-major) of the envs ``envs``."""
    return (envs[:, None] * n_robots + np.arange(n_robots)).ravel()


class Team:
    """One team size's vector env, its robots' memories and rollout buffers (SameStep autoreset:
    the final observation of a finished episode comes in ``info``, the returned one already
    starts the next)."""

    def __init__(self, cfg: PPOConfig, n_robots: int, seed: int):
        self.envs = CableVectorEnv(
            cfg.num_envs,
            task=cfg.task,
            n_robots=n_robots,
            frame="robot",
            observations=cfg.observations,
            autoreset_mode="SameStep",
            **dict(cfg.physics),  # type: ignore[arg-type]  # CableParams fields, checked by PPOConfig
        )
        self.params = self.envs.params
        self.history = History(self.params, cfg.num_envs * n_robots) if cfg.memory == "history" else None
        everyone = np.arange(cfg.num_envs)
        self.obs = self.inputs(self.envs.reset(seed=seed)[0], everyone, everyone)
        t, e, n = cfg.num_steps, cfg.num_envs, n_robots
        self.buf_obs = torch.zeros((t, e, n, cfg.inputs))
        self.privileged = cfg.critic == "privileged"
        self.buf_critic = torch.zeros((t, e, n, cfg.inputs + cfg.critic_extra)) if self.privileged else None
        self.buf_act, self.buf_logp, self.buf_val, self.buf_rew = (torch.zeros((t, e, n)) for _ in range(4))
        self.buf_done = torch.zeros((t, e))
        self.finished: list[tuple[float, bool]] = []  # (return, success) of episodes ended this update

    def inputs(self, obs: np.ndarray, envs: np.ndarray, started: np.ndarray) -> torch.Tensor:
        """The networks' inputs (E', N, F) for the new observations ``obs`` (E', N, k) of ``envs``;
        the memories of the envs ``started`` (whose episodes start with them) are cleared first."""
        if self.history is None:
            return torch.tensor(obs, dtype=torch.float32)
        n = self.params.n_robots
        if len(started):
            self.history.start(robot_rows(started, n), np.repeat(self.envs.briefing(started).delay, n))
        features = self.history.observe(obs.reshape(-1, obs.shape[-1]), robot_rows(envs, n))
        return torch.from_numpy(features.reshape(len(envs), n, -1))

    def critic_inputs(self, inputs: torch.Tensor, physics: np.ndarray | None = None) -> torch.Tensor:
        """What the robots' critics read for their actors' ``inputs`` (E', N, F): the same, or with the
        privileged critic also their episode's physics (default: the envs' now; ``physics`` (E', 5)
        for episodes the autoreset has already replaced)."""
        if not self.privileged:
            return inputs
        extra = torch.from_numpy(physics_inputs(self.envs.episode_physics() if physics is None else physics))
        return torch.cat([inputs, extra[:, None].expand(-1, inputs.shape[1], -1)], dim=-1)

    def volts(self, action: torch.Tensor) -> np.ndarray:
        """The commands (E, N) of the networks' ``action``s; the memories remember them."""
        p = self.params
        volts = np.clip(p.hold_voltage + p.max_voltage * action.numpy().astype(float), -p.max_voltage, p.max_voltage)
        if self.history is not None:
            self.history.command(volts.reshape(-1))
        return volts

    def step(self, action: torch.Tensor) -> tuple:
        """Step every env with the networks' ``action``s: the next inputs, and the env's reward,
        terminated, truncated and info; ``info["final_critic_inputs"]``: the truncated envs' last
        critic inputs."""
        ending = self.envs.episode_physics() if self.privileged else None  # before the autoreset draws anew
        obs, reward, terminated, truncated, info = self.envs.step(self.volts(action))
        if truncated.any():  # before their memories are cleared for the next episode
            ended = np.flatnonzero(truncated)
            final = self.inputs(info["final_obs"][ended], ended, ended[:0])
            info["final_critic_inputs"] = self.critic_inputs(final, None if ending is None else ending[ended])
        started = np.flatnonzero(info.get("episode_start", np.zeros(len(obs), dtype=bool)))
        return self.inputs(obs, np.arange(len(obs)), started), reward, terminated, truncated, info

    def stagger(self, agent: Agent, rng: np.random.Generator) -> int:
        """Start env b's episode at a different time (uniform over an episode), so rollouts mix
        every phase; returns the env-steps spent."""
        k_end = self.params.n_control_steps
        start = rng.permutation((np.arange(self.envs.num_envs) * k_end) // self.envs.num_envs)
        for k in range(k_end):
            if (start == k).any():
                obs = self.envs.reset(options={"reset_mask": start == k})[0]
                envs = np.flatnonzero(start == k)
                if self.history is None:  # every robot reads its sensors again, as the reset returns them
                    self.obs = self.inputs(obs, np.arange(len(obs)), envs)
                else:  # the others' memories hold this period's readings already
                    self.obs[envs] = self.inputs(obs[envs], envs, envs)
            with torch.no_grad():
                action = agent.act(self.obs, critic_x=self.critic_inputs(self.obs))[0]
            self.obs = self.step(action)[0]
        return k_end * self.envs.num_envs

    def collect(self, agent: Agent, cfg: PPOConfig) -> None:
        """One rollout of ``num_steps`` periods into the buffers."""
        for t in range(cfg.num_steps):
            critic_obs = self.critic_inputs(self.obs)
            with torch.no_grad():
                action, logp, _, value = agent.act(self.obs, critic_x=critic_obs)
            obs, reward, terminated, truncated, info = self.step(action)
            reward = reward * cfg.reward_scale - terminated * cfg.break_penalty
            rew = torch.tensor(np.repeat(reward[:, None], self.params.n_robots, axis=1), dtype=torch.float32)
            if truncated.any():  # the time limit: the episode would go on, so bootstrap from its last state
                with torch.no_grad():
                    final = agent.value(info["final_critic_inputs"])
                rew[torch.from_numpy(truncated)] += cfg.gamma * final
            self.buf_obs[t], self.buf_act[t], self.buf_logp[t], self.buf_val[t] = self.obs, action, logp, value
            if self.buf_critic is not None:
                self.buf_critic[t] = critic_obs
            self.buf_rew[t], self.buf_done[t] = rew, torch.from_numpy((terminated | truncated).astype(np.float32))
            if "_episode" in info:
                ended = info["_episode"]
                self.finished += list(zip(info["episode"]["r"][ended], info["episode"]["success"][ended]))
            self.obs = obs

    def advantages(self, agent: Agent, cfg: PPOConfig) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE(lambda) per agent; an episode end (done after step t) cuts the bootstrap."""
        with torch.no_grad():
            next_value = agent.value(self.critic_inputs(self.obs))
        adv = torch.zeros_like(self.buf_rew)
        last = torch.zeros_like(next_value)
        for t in reversed(range(cfg.num_steps)):
            following = next_value if t == cfg.num_steps - 1 else self.buf_val[t + 1]
            alive = (1.0 - self.buf_done[t])[:, None]
            delta = self.buf_rew[t] + cfg.gamma * following * alive - self.buf_val[t]
            last = delta + cfg.gamma * cfg.gae_lambda * alive * last
            adv[t] = last
        return adv, adv + self.buf_val

    def flat(self, agent: Agent, cfg: PPOConfig) -> tuple[torch.Tensor, ...]:
        """The rollout as one batch of agent-periods: observation, the critic's inputs, action,
        log-probability, advantage, return, value, the agent's next observation and whether it is
        of the same episode (for the smoothness loss)."""
        adv, ret = self.advantages(agent, cfg)
        following = torch.cat([self.buf_obs[1:], self.obs[None]])
        same_episode = (1.0 - self.buf_done)[:, :, None].expand_as(self.buf_act)
        width = self.buf_obs.shape[-1]
        obs = self.buf_obs.reshape(-1, width)
        critic = self.buf_critic
        return (
            obs,
            obs if critic is None else critic.reshape(-1, critic.shape[-1]),
            self.buf_act.reshape(-1),
            self.buf_logp.reshape(-1),
            adv.reshape(-1),
            ret.reshape(-1),
            self.buf_val.reshape(-1),
            following.reshape(-1, width),
            same_episode.reshape(-1),
        )


def ppo_update(
    agent: Agent,
    optimiser: torch.optim.Optimizer,
    batch: tuple[torch.Tensor, ...],
    cfg: PPOConfig,
    generator: torch.Generator,
) -> dict:
    """``update_epochs`` passes of the clipped surrogate (and the smoothness loss) over the
    rollout, in minibatches."""
    obs, critic_obs, act, old_logp, adv, ret, old_val, following, same_episode = batch
    size = len(obs)
    for _ in range(cfg.update_epochs):
        order = torch.randperm(size, generator=generator)
        for start in range(0, size, cfg.minibatch_size):
            mb = order[start : start + cfg.minibatch_size]
            _, logp, entropy, value = agent.act(obs[mb], act[mb], critic_obs[mb])
            ratio = (logp - old_logp[mb]).exp()
            a = adv[mb]
            a = (a - a.mean()) / (a.std() + 1e-8)
            pg_loss = torch.max(-a * ratio, -a * ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef)).mean()
            v_clipped = old_val[mb] + (value - old_val[mb]).clamp(-cfg.clip_coef, cfg.clip_coef)
            v_loss = 0.5 * torch.max((value - ret[mb]) ** 2, (v_clipped - ret[mb]) ** 2).mean()
            jump = (agent.mean(following[mb]) - agent.mean(obs[mb])).abs() * same_episode[mb]
            smooth_loss = jump.sum() / same_episode[mb].sum().clamp(min=1.0)
            loss = pg_loss - cfg.ent_coef * entropy.mean() + cfg.vf_coef * v_loss + cfg.smooth_coef * smooth_loss
            optimiser.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), cfg.max_grad_norm)
            optimiser.step()
    return {
        "pg_loss": pg_loss.item(),
        "v_loss": v_loss.item(),
        "smooth_loss": smooth_loss.item(),
        "action_std": agent.log_std.exp().item(),
    }


def validate(agent: Agent, cfg: PPOConfig) -> dict:
    """Strict successes and Eqn 2 cost of the deterministic policy on each team's validation
    targets (the standard validation draws of each task of ``validate_on``), on the twin; the
    successes per team size summed over the tasks, and per task."""
    weights = actor_weights(agent)
    cost, per_team = 0.0, dict.fromkeys(cfg.robots, 0)
    per_task: dict[str, dict[int, int]] = {}
    for name in cfg.validation_tasks:
        task, per_task[name] = get_task(name), {}
        for n in cfg.robots:
            params = cfg.params(n, name)
            targets, draw = standard_episodes(task, params, "validation", cfg.val_targets)
            if draw.paths is not None:  # a moving target: the paths replace the targets
                targets = None  # type: ignore[assignment]
            summary = summarize(
                run_episodes(
                    params,
                    team_policy(weights, params, observations=cfg.observations, remembers=cfg.memory),
                    targets,
                    **draw.episode_kwargs(),
                )
            )
            per_team[n] += summary["successes"]
            per_task[name][n] = summary["successes"]
            cost += summary["mean_cost"] / (len(cfg.robots) * len(cfg.validation_tasks))
    of = cfg.val_targets * len(cfg.robots) * len(cfg.validation_tasks)
    return {
        "successes": sum(per_team.values()),
        "of": of,
        "per_team": per_team,
        "per_task": per_task,
        "mean_cost": cost,
    }


def train(
    cfg: PPOConfig, checkpoint: Path | None = None, resume: bool = False, progress: bool = True
) -> tuple[Run, Agent]:
    """Train for ``cfg.num_updates`` updates, checkpointing every ``checkpoint_every``; ``resume``
    continues a checkpoint's network, optimiser, counters and curve (with fresh episodes: the
    environments are not checkpointed, so a resumed run is not bit-identical to an
    uninterrupted one)."""
    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(cfg.seed)
    agent = Agent(cfg)
    optimiser = torch.optim.Adam(agent.parameters(), lr=cfg.lr, eps=1e-5)
    run = load_checkpoint(checkpoint, cfg, agent, optimiser) if resume else Run(commit=git_commit())
    rng = np.random.default_rng([cfg.seed, run.update])
    generator = torch.Generator().manual_seed(cfg.seed * 1_000_003 + run.update)
    wall0, cpu0 = time.perf_counter() - run.wall_s, time.process_time() - run.cpu_s
    teams = [Team(cfg, n, seed=int(rng.integers(2**31))) for n in cfg.robots]
    for team in teams:
        run.env_steps += team.stagger(agent, rng)
    bar = tqdm(
        total=cfg.num_updates,
        initial=run.update,
        disable=not progress,
        unit="upd",
        desc=f"ppo N={','.join(map(str, cfg.robots))} {cfg.task}",
        file=sys.stderr,
    )
    while run.update < cfg.num_updates:
        for group in optimiser.param_groups:
            group["lr"] = cfg.lr * (1.0 - run.update / cfg.num_updates)
        for team in teams:
            team.finished = []
            team.collect(agent, cfg)
        parts = [team.flat(agent, cfg) for team in teams]
        stats = ppo_update(agent, optimiser, tuple(torch.cat(p) for p in zip(*parts)), cfg, generator)
        run.update += 1
        run.env_steps += cfg.steps_per_update
        finished = [f for team in teams for f in team.finished]
        if run.update % cfg.eval_every == 0 or run.update == cfg.num_updates:
            val = validate(agent, cfg)
            run.wall_s, run.cpu_s = time.perf_counter() - wall0, time.process_time() - cpu0
            point = {
                "update": run.update,
                "env_steps": run.env_steps,
                "wall_s": round(run.wall_s, 2),
                "cpu_s": round(run.cpu_s, 2),
                "val_successes": val["successes"],
                "val_of": val["of"],
                "val_per_team": val["per_team"],
                **({"val_per_task": val["per_task"]} if cfg.validate_on else {}),
                "val_mean_cost": val["mean_cost"],
                "train_return": float(np.mean([r for r, _ in finished])) if finished else None,
                "train_success": float(np.mean([s for _, s in finished])) if finished else None,
                **stats,
            }
            run.curve.append(point)
            key = [val["successes"], -val["mean_cost"]]
            if not run.best or key > run.best["key"]:
                run.best = {
                    "key": key,
                    "weights": actor_weights(agent),
                    "update": run.update,
                    "env_steps": run.env_steps,
                    "wall_s": point["wall_s"],
                    "validation": val,
                }
            bar.set_postfix(
                val=f"{val['successes']}/{val['of']}", cost=f"{val['mean_cost']:.3f}", std=f"{stats['action_std']:.3f}"
            )
        run.wall_s, run.cpu_s = time.perf_counter() - wall0, time.process_time() - cpu0
        if checkpoint is not None and (run.update % cfg.checkpoint_every == 0 or run.update == cfg.num_updates):
            save_checkpoint(checkpoint, cfg, agent, optimiser, run)
        bar.update(1)
    bar.close()
    for team in teams:
        team.envs.close()
    return run, agent


# -- checkpoints ---------------------------------------------------------------------------------
#: Adam's per-parameter state, each a tensor.
ADAM_STATE = ("step", "exp_avg", "exp_avg_sq")


def _checkpoint_arrays(agent: Agent, optimiser: torch.optim.Optimizer | None = None) -> dict[str, np.ndarray]:
    """The network's tensors (``agent.NAME``) and Adam's (``adam.I.KEY``, I the parameter's index),
    as numpy arrays; with no optimiser, zeros of the same shapes (what a checkpoint must hold)."""
    arrays = {f"agent.{k}": v.detach().numpy().copy() for k, v in agent.state_dict().items()}
    for i, p in enumerate(agent.parameters()):
        state = optimiser.state[p] if optimiser is not None else {}
        for key in ADAM_STATE:
            value = state.get(key)
            if value is None:  # a parameter Adam has not stepped yet: its state is zero
                value = torch.zeros(() if key == "step" else tuple(p.shape))
            arrays[f"adam.{i}.{key}"] = value.detach().numpy().copy()
    return arrays


def save_checkpoint(path: Path, cfg: PPOConfig, agent: Agent, optimiser: torch.optim.Optimizer, run: Run) -> None:
    """Network, optimiser, counters, curve and best-so-far, atomically, as data: the tensors in an
    ``.npz``, the rest one JSON record (:func:`cable_mj.methods.training.save_checkpoint`); nothing is unpickled, so
    loading a checkpoint can never run code."""
    groups = [{k: v for k, v in g.items() if k != "params"} for g in optimiser.param_groups]
    training.save_checkpoint(
        path,
        cfg.to_dict(),
        _checkpoint_arrays(agent, optimiser),
        {"run": dataclasses.asdict(run), "param_groups": groups},
    )


def load_checkpoint(path: Path | None, cfg: PPOConfig, agent: Agent, optimiser: torch.optim.Optimizer) -> Run:
    """Restore a run with this exact configuration into ``agent`` / ``optimiser``, or a one-line
    error naming the file (missing, not an npz, other settings, tensors of the wrong shape or
    not finite, a damaged run record)."""
    expected = _checkpoint_arrays(agent)
    arrays, progress = training.load_checkpoint(path, cfg.to_dict(), tuple(expected))
    for name, like in expected.items():
        training.check_array(path, name, arrays[name], like.shape)
    tensors = {k: torch.from_numpy(v.astype(np.float32)) for k, v in arrays.items()}
    try:
        run = Run(**progress["run"])
        groups = [{**g, "params": [], "betas": tuple(g["betas"])} for g in progress["param_groups"]]
        current = optimiser.param_groups[0]
        if (
            len(groups) != 1
            or set(groups[0]) != set(current)
            or any(type(groups[0][k]) is not type(v) for k, v in current.items() if k != "params")
        ):
            raise ValueError("the optimiser's settings are not Adam's")
        if not isinstance(run.update, int) or not 0 <= run.update <= cfg.num_updates:
            raise ValueError("counters out of range")
    except (KeyError, TypeError, ValueError) as err:
        raise CableMJError(f"checkpoint {show(path)} has a damaged run record ({err})") from None
    agent.load_state_dict({k[len("agent.") :]: t for k, t in tensors.items() if k.startswith("agent.")})
    params = list(agent.parameters())
    groups[0]["params"] = list(range(len(params)))
    state = {i: {key: tensors[f"adam.{i}.{key}"] for key in ADAM_STATE} for i in range(len(params))}
    optimiser.load_state_dict({"state": state, "param_groups": groups})
    return run


# -- the deployed controller ---------------------------------------------------------------------
def mlp_weights(mlp: nn.Sequential) -> dict:
    """A torch MLP as JSON-ready lists, what :class:`~cable_mj.methods.mlp.NumpyMLP` reads:
    ``layers`` of {"w": (in, out), "b": (out,)}."""
    return {
        "layers": [
            {
                "w": m.weight.detach().numpy().T.astype(float).tolist(),
                "b": m.bias.detach().numpy().astype(float).tolist(),
            }
            for m in mlp
            if isinstance(m, nn.Linear)
        ]
    }


def actor_weights(agent: Agent) -> dict:
    """The actor as JSON-ready lists (:func:`mlp_weights`)."""
    return mlp_weights(agent.actor)


def save_run(path: Path, cfg: PPOConfig, run: Run, command: str | None) -> None:
    """The best network in the project's controller schema (``n_robots`` null when trained on
    several team sizes: it serves any team), with the config, curve, budget and command."""
    n_robots = cfg.robots[0] if len(cfg.robots) == 1 else None
    meta = {
        "robots": cfg.robots,
        "task": cfg.task,
        "seed": cfg.seed,
        "observations": cfg.observations,
        "memory": cfg.memory,
        "hyperparameters": cfg.to_dict(),
        "picked_update": run.best["update"],
        "picked_env_steps": run.best["env_steps"],
        "validation": run.best["validation"],
        "updates": run.update,
        "env_steps": run.env_steps,
        "training_wall_s": round(run.wall_s, 1),
        "training_cpu_s": round(run.cpu_s, 1),
        "learning_curve": run.curve,
        "command": command,
        "commit": run.commit,
    }
    controller = {
        "frame": "robot",
        "observations": cfg.observations,
        "memory": cfg.memory,
        "systems": [run.best["weights"]],
    }
    save_controller(path, KIND, n_robots, controller, meta)
