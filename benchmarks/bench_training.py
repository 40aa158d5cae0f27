"""Training speed at N = 5, each trainer as a user runs it (``cable-mj train ...``), one run.

(a) ``ga``: the shipped GA recipe (``cable-mj train gfs --robots 5 --validation 50
    --seeded-fraction 1.0 --rule-mutation-rate 0.01``) for 1 and for 100 generations (by
    default); their difference over 99 is a generation (start-up, numba's build of the compiled
    loop, the knowledge seed's scoring and the file are in both), projected to the shipped run's
    100 generations. Fewer generations do not project: the first ones run faster than the later
    ones (why is not measured), so 1 and 3 gave 0.9 min for a run that took 3.1;
(b) ``qlearn``: ``cable-mj train qlearn --robots 5`` with its defaults, start to file;
(c) ``ppo``: ``cable-mj train ppo --robots 5 --total-env-steps S --update-epochs E``: env-steps
    per second of wall time, and the run's own training clock at its first validation with all 50
    targets held (from its learning curve; if the budget ends first, the env-steps where the
    shipped ``ppo5.json`` first held them, at this run's rate). ``--ppo-update-epochs 1``
    (``--ppo-env-steps 3000000``) is the quick recipe: each rollout seen once, so an update costs
    a quarter of the default's four passes, for a few more env-steps of the cheap twin.

First, a toy run of each trainer in a fresh numba cache builds the kernels (its own line), so
the timed runs measure training, as a user's runs do from the second on. Every run is on one
numba thread (the commands' default, for a shared machine) except the GA's, on
``--ga-threads T``: its 456 x 5 fuzzy evaluations per period are threaded, so on two quiet
cores ``--ga-threads 2`` is what a laptop user would pass (Q-learning's 100 episodes stay on one
thread, and PPO's numba threads compete with torch's; benchmarks/README.md), and PPO's torch, on
``--ppo-torch-threads T`` (its update's matrix products and activations). Each line gives wall
and CPU seconds (the child processes' user + system time). The last lines are
the figures against the aims (GA: 100 generations in 3 minutes; Q-learning: 1 minute; PPO:
50/50 validation successes in 3 minutes).

``--profile`` prints instead where PPO's time goes: one ``--ppo-env-steps`` run in this process
under cProfile, split into its learner's parts (the update, collecting, validation) and the torch
kernels the update is made of, and beside it torch's ``tanh`` (the networks' activation) timed
against ``sigmoid`` on a minibatch's hidden layer. Not part of the test suite
(tests/test_benchmarks.py only checks that it runs, at toy sizes).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import fastest, profiled  # benchmarks/timing.py, beside this script

ROOT = Path(__file__).resolve().parents[1]
GA_RECIPE = ["--robots", "5", "--validation", "50", "--seeded-fraction", "1.0", "--rule-mutation-rate", "0.01"]
#: ``cable-mj`` in this interpreter (the script's venv or PYTHONPATH=src).
CLI = "import sys; from cable_mj.cli import main; sys.exit(main(sys.argv[1:]))"
#: Trainers run first at their sweep budget "tiny", in a fresh numba cache, to build numba's
#: kernels: a user pays that build once per install (benchmarks/README.md), so the timed runs
#: measure training. The GA's compiled closed loop is built again in every process (it
#: is not cached), so its runs include it, as a user's do.
WARMED = ("gfs", "qlearn", "ppo")
#: The aims, in seconds.
AIMS = {"ga_100_generations": 180.0, "qlearn": 60.0, "ppo_to_50_of_50": 180.0}


def toy_argv(trainer: str) -> list[str]:
    """``cable-mj train TRAINER`` flags of its sweep budget "tiny" at N = 5: a few seconds."""
    from cable_mj import methods

    tiny = methods.get(trainer).training().budgets["tiny"]
    return [
        "--robots",
        "5",
        *(flag for key, value in tiny.items() for flag in (f"--{key.replace('_', '-')}", str(value))),
    ]


def ppo_argv(env_steps: int, torch_threads: int = 1, update_epochs: int = 4) -> list[str]:
    """``cable-mj train ppo`` flags of the PPO line at N = 5 (the other two: the command's defaults)."""
    steps, threads, epochs = str(env_steps), str(torch_threads), str(update_epochs)
    return ["--robots", "5", "--total-env-steps", steps, "--torch-threads", threads, "--update-epochs", epochs]


def train(*argv: str, out: Path, threads: int = 1) -> tuple[float, float]:
    """Wall and CPU seconds of one ``cable-mj train`` run on ``threads`` numba threads (its own
    process, as a user runs it)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", CLI, "train", *argv, "--threads", str(threads), "--out", str(out)],
        check=True,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


#: What ``--profile`` splits PPO's run into. The learner's parts, by their functions in
#: cable_mj/methods/ppo/learner.py (inclusive time), and torch's kernels, by cProfile's names of
#: its builtins (all their calls; the backward pass and Adam run only in the update).
PPO_PARTS = {"update": "ppo_update", "collecting": "collect", "validation": "validate"}
TORCH_KERNELS = {
    "tanh": "<built-in method torch.tanh>",
    "backward": "<method 'run_backward' of 'torch._C._EngineBase' objects>",
    "linear layers": "<built-in method torch._C._nn.linear>",
    "Adam": "_single_tensor_adam",
}


def ppo_split(env_steps: int) -> tuple[float, dict[str, float], dict[str, float]]:
    """(seconds, learner parts and the rest, torch kernels) of ``cable-mj train ppo --robots 5`` for
    ``env_steps`` in this process (one numba and one torch thread, the command's defaults), under
    cProfile; its file goes to a temporary directory."""
    from cable_mj.cli import main as cli

    with tempfile.TemporaryDirectory() as tmp:
        argv = ["train", "ppo", *ppo_argv(env_steps), "--out", f"{tmp}/ppo5.json"]
        with contextlib.redirect_stdout(io.StringIO()):  # its "wrote ..." line
            total, table = profiled(cli, argv)
    parts = dict.fromkeys(PPO_PARTS, 0.0)
    kernels = dict.fromkeys(TORCH_KERNELS, 0.0)
    learner = os.path.join("methods", "ppo", "learner.py")
    for (path, _, name), (_, _, _, inclusive, _) in table.items():
        for part, fn in PPO_PARTS.items():
            if path.endswith(learner) and name == fn:
                parts[part] += inclusive
        for kernel, fn in TORCH_KERNELS.items():
            if name == fn:
                kernels[kernel] += inclusive
    parts["rest"] = total - sum(parts.values())  # start-up, imports, checkpoints, the file
    return total, parts, kernels


def print_ppo_profile(env_steps: int) -> None:
    import torch

    total, parts, kernels = ppo_split(env_steps)
    print(f"ppo {env_steps / 1e6:.2f} M env-steps under cProfile: {total:.1f} s")
    for title, split in (("learner", parts), ("torch kernels", kernels)):
        print(f"{title}: " + ", ".join(f"{part} {t:.1f} s ({100 * t / total:.0f}%)" for part, t in split.items()))
    torch.set_num_threads(1)
    hidden = torch.randn(4096, 64)  # a minibatch's hidden layer (minibatch_size x hidden)
    tanh, sigmoid = (1e3 * fastest(lambda f=f: f(hidden), 50) for f in (torch.tanh, torch.sigmoid))
    print(
        f"torch.tanh vs torch.sigmoid on a (4096, 64) float32 tensor, 1 thread: {tanh:.2f} ms vs {sigmoid:.2f} ms ({tanh / sigmoid:.1f}x)"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ppo-env-steps", type=int, default=2_000_000, help="PPO's budget here (default 2 M)")
    parser.add_argument("--qlearn-episodes", type=int, help="Q-learning episodes (default: its own)")
    parser.add_argument("--ga-generations", type=int, nargs=2, default=(1, 100), metavar=("FEW", "MORE"))
    parser.add_argument(
        "--ga-threads", type=int, default=1, help="numba threads of the GA runs (default 1, the command's own default)"
    )
    parser.add_argument(
        "--ppo-torch-threads",
        type=int,
        default=1,
        help="torch threads of the PPO run (default 1, the command's own default)",
    )
    parser.add_argument(
        "--ppo-update-epochs",
        type=int,
        default=4,
        help="passes over each rollout of the PPO run (default 4, the command's own default)",
    )
    parser.add_argument("--profile", action="store_true", help="where PPO's time goes, instead of the timed runs")
    args = parser.parse_args()
    if args.profile:
        print_ppo_profile(args.ppo_env_steps)
        return 0
    print(
        f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; N = 5, GA on {args.ga_threads} thread(s), "
        f"PPO's torch on {args.ppo_torch_threads}"
    )
    projected = {}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")  # the children's: fresh, then warm
        builds = {name: train(name, *toy_argv(name), out=Path(tmp) / f"toy-{name}.json")[0] for name in WARMED}
        print("toy runs in a fresh numba cache (its build): " + ", ".join(f"{n} {t:.1f} s" for n, t in builds.items()))
        few, more = args.ga_generations
        ga = {
            g: train("gfs", *GA_RECIPE, "--generations", str(g), out=Path(tmp) / f"ga{g}.json", threads=args.ga_threads)
            for g in (few, more)
        }
        per_generation = (ga[more][0] - ga[few][0]) / (more - few)
        cpu_per_generation = (ga[more][1] - ga[few][1]) / (more - few)
        print(f"ga {few} generations: {ga[few][0]:.1f} s wall, {ga[few][1]:.1f} s CPU")
        print(f"ga {more} generations: {ga[more][0]:.1f} s wall, {ga[more][1]:.1f} s CPU")
        print(f"ga per generation: {per_generation:.2f} s wall, {cpu_per_generation:.2f} s CPU")
        projected["ga_100_generations"] = ga[few][0] + (100 - few) * per_generation

        episodes = [] if args.qlearn_episodes is None else ["--episodes", str(args.qlearn_episodes)]
        wall, cpu = train("qlearn", "--robots", "5", *episodes, out=Path(tmp) / "qlearn5.json")
        print(f"qlearn defaults{' ' + ' '.join(episodes) if episodes else ''}: {wall:.1f} s wall, {cpu:.1f} s CPU")
        projected["qlearn"] = wall

        ppo_out = Path(tmp) / "ppo5.json"
        ppo_args = ppo_argv(args.ppo_env_steps, args.ppo_torch_threads, args.ppo_update_epochs)
        wall, cpu = train("ppo", *ppo_args, out=ppo_out)
        meta = json.loads(ppo_out.read_text())["metadata"]
        print(
            f"ppo {meta['env_steps'] / 1e6:.2f} M env-steps, {meta['hyperparameters']['update_epochs']} epoch(s) "
            f"per update: {wall:.1f} s wall, {cpu:.1f} s CPU, "
            f"{meta['env_steps'] / wall:,.0f} env-steps/s"
        )
        held = [r for r in meta["learning_curve"] if r["val_successes"] == r["val_of"]]
        if held:  # the run's own clock at its first validation with every target held
            print(
                f"ppo: all {held[0]['val_of']} validation targets held at update {held[0]['update']}, "
                f"{held[0]['env_steps'] / 1e6:.2f} M env-steps, {held[0]['wall_s']:.1f} s into training"
            )
            projected["ppo_to_50_of_50"] = held[0]["wall_s"]
        else:
            shipped = json.loads((ROOT / "controllers" / "ppo5.json").read_text())["metadata"]["learning_curve"]
            steps = next(r["env_steps"] for r in shipped if r["val_successes"] == r["val_of"])
            print(
                f"ppo: not every validation target held within the budget; the shipped run held them at "
                f"{steps / 1e6:.2f} M env-steps (projected at this run's rate)"
            )
            projected["ppo_to_50_of_50"] = steps / (meta["env_steps"] / wall)
    for name, seconds in projected.items():
        verdict = "met" if seconds <= AIMS[name] else "not met"
        print(f"{name}: {seconds / 60:.1f} min (aim {AIMS[name] / 60:.0f} min: {verdict})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
