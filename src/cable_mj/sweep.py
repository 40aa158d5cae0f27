"""Seeds with confidence intervals: every (method, N, task, seed) training and its evaluation as
a Ray task, and the multi-seed report.

``run_sweep`` starts an embedded local Ray cluster (``ray.init()``) or joins one (``address``),
so the same call runs on a laptop or a cluster. Each run lives in its own folder under ``out``
(``<method>/n<N>/<task>/seed<k>/``): ``controller.json``, its checkpoint while it trains,
``curve.json`` (validation success vs env-steps and wall time), ``config.json`` (the method's
config, the budget, the code commit) and ``metrics.json`` last (the test summary and the
training cost), which marks the run done: a restarted sweep skips done runs and resumes the
others from their checkpoints.

``report`` pools each (method, N, task) over its seeds: strict successes over every seed's test
episodes with a **Wilson** 95 % score interval on the pooled count (seeds x targets Bernoulli
trials; it does not widen for between-seed spread, which the per-seed column shows), mean
arrival time, training wall / CPU time and env-steps per run (mean over seeds), and the
learning curves of the seeds (mean, band = min..max over seeds) against env-steps and wall time.

Budgets: ``default`` uses each trainer's defaults for the team; ``laptop`` cuts the two slow
trainers to what a 2-core machine runs in about an hour for 5 seeds at N = 3 and 5 (GA: 20
generations; PPO: 2 M env-steps, where the shipped runs held validation from 1.7-1.9 M), the
budget stated in every run's config and the report; ``tiny`` a few seconds per run (the test's).
"""

from __future__ import annotations

import dataclasses
import json
import math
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


# -- the report --------------------------------------------------------------------------------
def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score 95 % interval of a binomial proportion."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def report(out: str | Path, to: str | Path | None = None) -> dict:
    """The multi-seed table (``sweep.md``, ``sweep.json``) and the learning curves
    (``fig_curves.png``) of every finished run under ``out``, written to ``to`` (default ``out``)."""
    out = Path(out)
    to = out if to is None else Path(to)
    done = sorted(out.glob("*/n*/*/seed*/metrics.json"))
    if not done:
        raise CableMJError(f"no finished runs under {out} (no */n*/*/seed*/metrics.json)")
    groups: dict[tuple, list] = {}
    for path in done:
        m = json.loads(path.read_text())
        m["curve"] = json.loads((path.parent / "curve.json").read_text())
        s = m["spec"]
        groups.setdefault((s["method"], s["n_robots"], s["task"]), []).append(m)
    rows = []
    for (method, n, task), runs in sorted(groups.items()):
        k = sum(r["test"]["successes"] for r in runs)
        total = sum(r["test"]["n"] for r in runs)
        low, high = wilson(k, total)
        arrivals = [r["test"]["mean_arrival_s"] for r in runs if r["test"]["mean_arrival_s"] is not None]
        cpu = [r["cpu_s"] for r in runs if r["cpu_s"] is not None]
        rows.append({"method": method, "n_robots": n, "task": task, "seeds": len(runs), "successes": k, "n": total,
                     "success_rate": k / total, "wilson_low": low, "wilson_high": high,
                     "per_seed": [r["test"]["successes"] for r in runs],
                     "mean_arrival_s": float(np.mean(arrivals)) if arrivals else None,
                     "wall_s": float(np.mean([r["wall_s"] for r in runs])),
                     "cpu_s": float(np.mean(cpu)) if cpu else None,
                     "env_steps": float(np.mean([r["env_steps"] for r in runs]))})
    command = sweep_command(done)
    lines = [f"Finished runs of `{command}`. Strict success pooled over seeds x test episodes; 95 % Wilson "
             "score interval on the pooled count (per-seed successes beside it). Training cost per run, mean "
             "over seeds.", "",
             "| method | N | task | seeds | success | 95 % interval | per seed | arrival mean (s) | train wall (s) | "
             "train CPU (s) | env-steps |", "|" + "---|" * 11]
    for r in rows:
        cpu = "—" if r["cpu_s"] is None else f"{r['cpu_s']:.0f}"
        arrival = "—" if r["mean_arrival_s"] is None else f"{r['mean_arrival_s']:.2f}"
        lines.append(f"| {r['method']} | {r['n_robots']} | {r['task']} | {r['seeds']} | {r['successes']}/{r['n']} "
                     f"({100 * r['success_rate']:.1f} %) | {100 * r['wilson_low']:.1f}-{100 * r['wilson_high']:.1f} % | "
                     f"{' '.join(map(str, r['per_seed']))} | {arrival} | {r['wall_s']:.0f} | {cpu} | "
                     f"{r['env_steps'] / 1e6:.2f} M |")
    text = "\n".join(lines) + "\n"
    OutputFile(to / "sweep.md", "report").write_text(text)
    OutputFile(to / "sweep.json", "report").write_text(json.dumps({"command": command, "rows": rows}, indent=1) + "\n")
    _curves(to, groups)
    return {"rows": rows, "text": text}


def sweep_command(done: list[Path]) -> str:
    """The ``cable-mj sweep`` command that makes the finished runs ``done`` (their metrics files):
    every method, team, task and seed count they cover, and their budget."""
    configs = [json.loads((path.parent / "config.json").read_text()) for path in done]
    runs = [c["spec"] for c in configs]

    def values(key):
        return " ".join(map(str, sorted({r[key] for r in runs})))
    budget = "/".join(sorted({c["budget"] for c in configs}))
    return (f"cable-mj sweep --methods {values('method')} --robots {values('n_robots')} --tasks {values('task')} "
            f"--seeds {max(r['seed'] for r in runs) + 1} --budget {budget}")


def _curves(out: Path, groups: dict) -> None:
    """Validation success vs env-steps and vs wall time: mean over seeds, band min..max."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4), layout="constrained")
    axes = fig.subplots(1, 2)
    for k, ((method, n, task), runs) in enumerate(sorted(groups.items())):
        color = f"C{k % 10}"  # one colour per cell on both panels
        for ax, key in zip(axes, ("env_steps", "wall_s")):
            curves = [[(p[key], p["success"]) for p in r["curve"] if p[key] is not None] for r in runs]
            curves = [c for c in curves if c]
            if not curves:
                continue
            length = min(len(c) for c in curves)
            x = np.mean([[p[0] for p in c[:length]] for c in curves], axis=0)
            y = np.array([[p[1] for p in c[:length]] for c in curves])
            ax.plot(x, y.mean(axis=0), color=color, label=f"{method} N={n} {task}")
            ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=color, alpha=0.2)
    for ax, label in zip(axes, ("env-steps", "wall time (s)")):
        ax.set_xlabel(label)
        ax.set_ylabel("validation success (strict)")
        ax.set_ylim(-0.02, 1.02)
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:  # runs without curves (or wall times) draw nothing
            ax.legend(fontsize=7)
    with OutputFile(out / "fig_curves.png", "figure").staged() as path:
        fig.savefig(path, dpi=90)
