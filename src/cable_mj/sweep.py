"""Many seeds: every (method, N, task, seed) training and its evaluation as a Ray task.

``run_sweep`` starts an embedded local Ray cluster (``ray.init()``) or joins one (``address``),
so the same call runs on a laptop or a cluster. Each run lives in its own folder under ``out``
(``<method>/n<N>/<task>/seed<k>/``): ``controller.json``, its checkpoint while it trains,
``curve.json`` (validation success vs env-steps and wall time), ``config.json`` (the method's
config, the budget, the code commit) and ``metrics.json`` last (the test summary and the
training cost), which marks the run done: a restarted sweep skips done runs and resumes the
others from their checkpoints.

Every run also writes ``episodes.json`` (its test episodes, one row each); the report over the
runs, with the statistics over seeds, is :mod:`cable_mj.sweep_report`.

Budgets: ``default`` uses each trainer's defaults for the team; ``laptop`` cuts the two slow
trainers to what a 2-core machine runs in about an hour for 5 seeds at N = 3 and 5 (GA: 20
generations; PPO: 2 M env-steps, where the shipped runs held validation from 1.7-1.9 M), the
budget stated in every run's config and the report; ``tiny`` a few seconds per run (the test's).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.outputs import OutputFile

METHODS = ("gfs", "qlearn", "ppo")
BUDGETS = ("default", "laptop", "tiny")
#: Per-method settings of the tiny budget (and the test episodes it scores).
TINY = {"ppo": {"total_env_steps": 192, "num_envs": 8, "num_steps": 8, "minibatch_size": 64, "eval_every": 2,
                "val_targets": 2},
        "qlearn": {"episodes": 20, "batch": 10, "min_visits": 1, "max_epochs": 50},
        "gfs": {"population": 4, "generations": 2, "scenarios": 2, "validation": 2, "elite": 1, "tournament": 2}}
TINY_TEST = 4
#: Per-method settings of the laptop budget (Q-learning keeps its defaults: about 1 and 4 minutes).
LAPTOP = {"ppo": {"total_env_steps": 2_000_000}, "qlearn": {}, "gfs": {"generations": 20}}


def _settings(method: str, budget: str) -> dict:
    return {"tiny": TINY, "laptop": LAPTOP}.get(budget, {}).get(method, {})


@dataclasses.dataclass(frozen=True)
class RunSpec:
    method: str
    n_robots: int
    task: str
    seed: int

    def folder(self, out: Path) -> Path:
        return Path(out) / self.method / f"n{self.n_robots}" / self.task / f"seed{self.seed}"


def specs(methods, robots, tasks, seeds: int) -> list[RunSpec]:
    """Every run of the sweep, after checking the names (one-line errors)."""
    from cable_mj.tasks import get_task

    for m in methods:
        if m not in METHODS:
            raise CableMJError(f"unknown sweep method {m!r}; expected some of {METHODS}")
    for t in tasks:
        get_task(t)
    if seeds < 1 or any(n < 3 for n in robots):
        raise CableMJError("need --seeds >= 1 and team sizes >= 3")
    return [RunSpec(m, n, t, s) for m in methods for n in robots for t in tasks for s in range(seeds)]


# -- one run -----------------------------------------------------------------------------------
def _train_ppo(spec: RunSpec, budget: str, folder: Path, params) -> dict:
    from cable_mj import ppo

    settings = _settings("ppo", budget)
    cfg = ppo.PPOConfig(robots=(spec.n_robots,), task=spec.task, seed=spec.seed, **settings)
    ckpt = folder / "checkpoint.pt"
    run, _ = ppo.train(cfg, checkpoint=ckpt, resume=ckpt.exists(), progress=False)
    ppo.save_run(folder / "controller.json", cfg, run, f"sweep {spec}")
    curve = [{"env_steps": p["env_steps"], "wall_s": p["wall_s"], "success": p["val_successes"] / p["val_of"]}
             for p in run.curve]
    return {"config": cfg.to_dict(), "env_steps": run.env_steps, "wall_s": run.wall_s, "cpu_s": run.cpu_s,
            "curve": curve, "commit": run.commit}


def _train_qlearn(spec: RunSpec, budget: str, folder: Path, params) -> dict:
    from cable_mj import qlearning

    cfg = qlearning.QConfig.for_team(spec.n_robots, task=spec.task, seed=spec.seed, **_settings("qlearn", budget))
    ckpt = folder / "checkpoint.npz"
    tables = qlearning.train(params, cfg, checkpoint=ckpt, resume=ckpt.exists(), progress=False)
    weights, reports = qlearning.distil(cfg, params, tables)
    qlearning.save_run(folder / "controller.json", cfg, params, tables, weights, reports)
    points = qlearning.curve_points(cfg, tables.episode)
    curve = [{"env_steps": int(e * params.n_control_steps), "wall_s": None, "success": float(ok) / cfg.validation}
             for e, ok in zip(points, tables.curve["validation_successes"])]
    return {"config": cfg.to_dict(), "env_steps": tables.episode * params.n_control_steps, "wall_s": tables.wall_s,
            "cpu_s": tables.cpu_s, "curve": curve, "commit": _commit()}


def _train_gfs(spec: RunSpec, budget: str, folder: Path, params) -> dict:
    from cable_mj import gfs

    cfg = gfs.GAConfig.for_team(spec.n_robots, task=spec.task, seed=spec.seed, **_settings("gfs", budget))
    ckpt = folder / "checkpoint.npz"
    genes, state, meta = gfs.train(cfg, ckpt, resume=ckpt.exists(), progress=False, params=params)
    gfs.save_team(folder / "controller.json", genes, meta, cfg.frame, cfg.kind)
    per_generation = meta["train_scenarios"] * params.n_control_steps
    steps = [cfg.population * per_generation] + [(cfg.population - cfg.elite) * per_generation] * (cfg.generations - 1)
    used = np.cumsum(steps)
    curve = [{"env_steps": int(used[g]), "wall_s": None, "success": float(ok) / cfg.validation}
             for g, ok in enumerate(state.curve["validation_successes"])]
    return {"config": dataclasses.asdict(cfg), "env_steps": int(used[-1]), "wall_s": meta["training_wall_s"],
            "cpu_s": meta["training_cpu_s"], "curve": curve, "commit": meta["commit"]}


TRAINERS = {"ppo": _train_ppo, "qlearn": _train_qlearn, "gfs": _train_gfs}


def _commit() -> str:
    from cable_mj.controller_io import git_commit

    return git_commit()


def run_one(spec: RunSpec, out: str, budget: str) -> dict:
    """Train ``spec`` (resuming its checkpoint), score it on the task's test episodes, write its
    files; ``metrics.json`` last. Returns the metrics."""
    from cable_mj.methods import load_policy
    from cable_mj.rollout import episode_rows, run_episodes, summarize
    from cable_mj.tasks import get_task, standard_episodes

    folder = spec.folder(Path(out))
    folder.mkdir(parents=True, exist_ok=True)
    task = get_task(spec.task)
    params = task.params(n_robots=spec.n_robots)
    trained = TRAINERS[spec.method](spec, budget, folder, params)
    targets, draw = standard_episodes(task, params, "test", TINY_TEST if budget == "tiny" else None)
    policy = load_policy(spec.method, params, folder / "controller.json")
    episodes = run_episodes(params, policy, None if draw.paths is not None else targets, **draw.episode_kwargs())
    summary = summarize(episodes)
    rows = episode_rows(episodes, targets if draw.paths is None else draw.paths[:, 0])
    OutputFile(folder / "episodes.json", "test episodes").write_text(json.dumps(rows, indent=1) + "\n")
    OutputFile(folder / "curve.json", "learning curve").write_text(json.dumps(trained["curve"], indent=1) + "\n")
    OutputFile(folder / "config.json", "run config").write_text(json.dumps(
        {"spec": dataclasses.asdict(spec), "budget": budget, "config": trained["config"], "commit": trained["commit"]},
        indent=1) + "\n")
    metrics = {"spec": dataclasses.asdict(spec), "test": summary, "env_steps": trained["env_steps"],
               "wall_s": trained["wall_s"], "cpu_s": trained["cpu_s"]}
    OutputFile(folder / "metrics.json", "run metrics").write_text(json.dumps(metrics, indent=1) + "\n")
    return metrics


# -- the sweep ---------------------------------------------------------------------------------
def run_sweep(runs: list[RunSpec], out: str | Path, budget: str = "default", address: str | None = None,
              num_cpus: int | None = None, progress: bool = True) -> list[dict]:
    """Every unfinished run as a Ray task (one CPU each); one progress bar; the metrics of all."""
    try:
        import ray
    except ModuleNotFoundError:
        raise CableMJError("the sweep runs on Ray: pip install 'cable_mj[sweep]'") from None
    from tqdm import tqdm

    if budget not in BUDGETS:
        raise CableMJError(f"unknown budget {budget!r}; expected one of {BUDGETS}")
    out = Path(out)
    todo = [s for s in runs if not (s.folder(out) / "metrics.json").exists()]
    if todo:
        started = not ray.is_initialized()
        if started:
            ray.init(address=address, num_cpus=None if address else num_cpus, include_dashboard=False,
                     log_to_driver=False, configure_logging=False)
        remote = ray.remote(num_cpus=1)(run_one)
        pending = {remote.remote(s, str(out.resolve()), budget): s for s in todo}
        bar = tqdm(total=len(runs), initial=len(runs) - len(todo), disable=not progress, unit="run", desc="sweep",
                   file=sys.stderr)
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    spec = pending.pop(ref)
                    ray.get(ref)
                    bar.update()
                    bar.set_postfix_str(f"{spec.method} N={spec.n_robots} {spec.task} seed {spec.seed}")
        finally:
            bar.close()
            if started:
                ray.shutdown()
    return [json.loads((s.folder(out) / "metrics.json").read_text()) for s in runs]
