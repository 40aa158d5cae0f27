"""Stable-Baselines3's PPO, as it is, on Reach3 over the batched twin, scored by the project's
evaluator on the 100 test targets.

    python examples/train_sb3.py [--timesteps 3000000] [--num-envs 256] [--seed 0] [--backend mujoco]

Trains on :class:`cable_mj.integrations.sb3.CableSB3VecEnv` (the twin, rewards scaled to order 1
by :func:`cable_mj.envs.gymnasium.unit_reward_scale`), then runs the trained network's deterministic action
closed-loop with :func:`cable_mj.envs.rollout.run_episodes` (MuJoCo by default) and prints the strict
successes as ``S/100`` on its last line. SB3's network reads all three robots' inputs: it is a
**centralised** team policy, not a decentralised one (docs/own-controller.md). Needs
``pip install 'cable_mj[sb3]'``.

Measured (``nice -n 10 python examples/train_sb3.py``, seed 0, 2 cores shared with other jobs at
load 6-8.5): 99/100 strict (99/100 arrive) on MuJoCo after 3.0 M env steps, 1060 s wall, 670 s
CPU; with 1.5 M steps, 38/100. Not the 5 minutes asked for on that machine.
"""

import argparse
import sys
import time

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--timesteps", type=int, default=3_000_000, help="env steps to train (default: 3 M)")
parser.add_argument("--num-envs", type=int, default=256, help="teams stepped as one batch (default: 256)")
parser.add_argument("--seed", type=int, default=0, help="seed of the env draws and the network (default: 0)")
parser.add_argument("--backend", choices=("mujoco", "twin"), default="mujoco", help="scoring physics (default: mujoco)")
parser.add_argument("--verbose", type=int, choices=(0, 1), default=0, help="1: SB3's training log on stdout")
args = parser.parse_args()
if args.timesteps < 1 or args.num_envs < 1 or args.seed < 0:
    parser.exit(2, "train_sb3.py: --timesteps and --num-envs must be positive, --seed >= 0\n")

import torch  # noqa: E402  (after the argument checks: torch is slow to import)
from stable_baselines3 import PPO  # noqa: E402

from cable_mj.envs.gymnasium import unit_reward_scale  # noqa: E402
from cable_mj.envs.rollout import run_episodes, summarize  # noqa: E402
from cable_mj.envs.target_sets import scenario_set  # noqa: E402
from cable_mj.integrations.sb3 import CableSB3VecEnv, team_policy  # noqa: E402
from cable_mj.physics.params import CableParams  # noqa: E402

torch.set_num_threads(1)  # a 64-unit network gains nothing from more, and a shared machine loses
params = CableParams(n_robots=3)
# Staggered starts: every rollout sees every phase of an episode, not all teams the same one.
env = CableSB3VecEnv(args.num_envs, n_robots=3, reward_scale=unit_reward_scale(params), stagger=True)
env.seed(args.seed)
# ReLU, not SB3's default tanh: torch's CPU tanh costs some 25 times a ReLU, and dominated the run.
# Exploration std e^-1 = 0.37 V, not 1 V: larger jumps ring the undamped object.
model = PPO(
    "MlpPolicy",
    env,
    n_steps=64,
    batch_size=4096,
    n_epochs=4,
    learning_rate=3e-4,
    gamma=0.99,
    policy_kwargs={"activation_fn": torch.nn.ReLU, "log_std_init": -1.0},
    seed=args.seed,
    device="cpu",
    verbose=args.verbose,
)
start, cpu_start = time.perf_counter(), time.process_time()
model.learn(args.timesteps, progress_bar=False)
train_s, cpu_s = time.perf_counter() - start, time.process_time() - cpu_start
env.close()
print(
    f"trained {model.num_timesteps} env steps in {train_s:.0f} s wall, {cpu_s:.0f} s CPU "
    f"({model.num_timesteps / train_s:.0f} steps/s)",
    file=sys.stderr,
)

policy = team_policy(model, params.n_robots, name="sb3-ppo (centralised)")
summary = summarize(run_episodes(params, policy, scenario_set(params, "test"), backend=args.backend))
print(f"{policy.name} on {args.backend}: {summary['arrivals']}/100 arrive, mean cost {summary['mean_cost']:.3f}")
print(f"{summary['successes']}/{summary['n']}")
