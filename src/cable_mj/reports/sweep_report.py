"""The multi-seed report of a sweep (``cable-mj sweep-report``): seeds as the statistical unit.

Per (method, N, task), over the seeds that finished: the interquartile mean of the per-seed
strict success rates with a stratified-bootstrap 95 % interval over seeds (:mod:`cable_mj.reports.intervals`,
through rliable), the per-seed successes, the pooled count with its Wilson interval (seeds x
episodes trials: narrower than the spread between seeds, kept for comparison), mean arrival,
the training cost per run (wall, CPU, env-steps; mean over seeds), and where a controller of
that method, team and task ships, its score on the same test episodes and its rank among the
seeds (is the shipped file the lucky seed?). Between every two methods on the same (N, task):
the probability that a run of one beats a run of the other. Per (method, N) over two tasks or
more: the performance profile (``fig_profiles.png``).

Written to ``to``: ``sweep.md``, ``sweep.json`` (everything above), ``fig_curves.png``
(validation success vs env-steps and wall time, mean and min..max band over seeds), and the
tidy tables people feed to rliable, pandas or marl-eval without rerunning the sweep:
``episodes.csv`` (one row per test episode of every run), ``seeds.csv`` (one row per run) and
``curves.csv`` (one row per learning-curve point of every run).
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
from pathlib import Path

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.io.outputs import OutputFile, claim, show
from cable_mj.reports import intervals
from cable_mj.reports.sweep_files import DamagedRun, load_run, safe_text

EPISODE_FIELDS = (
    "method",
    "n_robots",
    "task",
    "seed",
    "episode",
    "target_x",
    "target_y",
    "success",
    "arrived",
    "arrival_s",
    "cost",
    "sse_m",
    "broken",
    "settling_s",
    "energy_j",
    "mean_abs_dv_v",
    "ripple_v",
)
SEED_FIELDS = (
    "method",
    "n_robots",
    "task",
    "seed",
    "successes",
    "n",
    "success_rate",
    "mean_arrival_s",
    "mean_cost",
    "env_steps",
    "train_wall_s",
    "train_cpu_s",
    "commit",
    "budget",
)
#: Every file the report writes.
REPORT_FILES = (
    "sweep.md",
    "sweep.json",
    "episodes.csv",
    "seeds.csv",
    "curves.csv",
    "fig_curves.png",
    "fig_profiles.png",
)
CURVE_FIELDS = ("method", "n_robots", "task", "seed", "point", "env_steps", "wall_s", "validation_success")


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score 95 % interval of a binomial proportion."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def load_runs(out: Path) -> tuple[dict[tuple, list[dict]], list[tuple[str, str]]]:
    """Every finished run under ``out`` whose files check out (:func:`cable_mj.reports.sweep_files.load_run`:
    its metrics, config, curve and episodes), grouped by (method, N, task), each group in seed
    order; and (folder, reason) for every run folder left out (in path order)."""
    from cable_mj.reports.sweep import BUDGETS, sweep_methods

    if not out.is_dir():
        raise CableMJError(f"sweep folder {show(out)} is not a directory")
    groups: dict[tuple, list] = {}
    left_out = []
    for path in sorted(out.glob("*/n*/*/seed*/metrics.json")):
        try:
            run = load_run(path.parent, out, sweep_methods(), BUDGETS)
        except DamagedRun as err:
            left_out.append((safe_text(str(path.parent.relative_to(out))), safe_text(str(err))))
            continue
        s = run["spec"]
        groups.setdefault((s["method"], s["n_robots"], s["task"]), []).append(run)
    if not groups:
        why = f"; {len(left_out)} left out, e.g. {left_out[0][0]}: {left_out[0][1]}" if left_out else ""
        raise CableMJError(f"no finished runs under {show(out)} (no */n*/*/seed*/metrics.json that checks out){why}")
    return {key: sorted(runs, key=lambda r: r["spec"]["seed"]) for key, runs in groups.items()}, left_out


def _rate(run: dict) -> float:
    return run["test"]["successes"] / run["test"]["n"]


def shipped_score(method: str, n: int, task: str, count: int) -> dict | None:
    """The shipped controller's strict successes on the task's first ``count`` test episodes
    (the ones the sweep's runs met), or None where none ships for exactly this task."""
    from cable_mj import methods
    from cable_mj.envs.rollout import run_episodes
    from cable_mj.envs.tasks import get_task, standard_episodes
    from cable_mj.methods import controller_for, load_policy

    if not methods.get(method).takes_file:
        return None
    try:
        path, trained_on = controller_for(method, n, task)
    except CableMJError:
        return None
    if trained_on != task:
        return None
    spec = get_task(task)
    params = spec.params(n_robots=n)
    targets, draw = standard_episodes(spec, params, "test", count)
    episodes = run_episodes(
        params, load_policy(method, params, path), None if draw.paths is not None else targets, **draw.episode_kwargs()
    )
    return {"file": path.name, "successes": int(episodes.success.sum()), "n": count}


def _rank(value: int, others: list[int]) -> int:
    """1 + how many of ``others`` score strictly higher."""
    return 1 + sum(o > value for o in others)


def summary_rows(groups: dict[tuple, list], shipped: bool = True) -> list[dict]:
    rows = []
    for (method, n, task), runs in sorted(groups.items()):
        k = sum(r["test"]["successes"] for r in runs)
        total = sum(r["test"]["n"] for r in runs)
        low, high = wilson(k, total)
        arrivals = [r["test"]["mean_arrival_s"] for r in runs if r["test"]["mean_arrival_s"] is not None]
        cpu = [r["cpu_s"] for r in runs if r["cpu_s"] is not None]
        per_seed = [r["test"]["successes"] for r in runs]
        row = {
            "method": method,
            "n_robots": n,
            "task": task,
            "seeds": len(runs),
            "seed_ids": [r["spec"]["seed"] for r in runs],
            "per_seed": per_seed,
            "iqm": intervals.iqm([_rate(r) for r in runs]),
            "successes": k,
            "n": total,
            "success_rate": k / total,
            "wilson_low": low,
            "wilson_high": high,
            "mean_arrival_s": float(np.mean(arrivals)) if arrivals else None,
            "wall_s": float(np.mean([r["wall_s"] for r in runs])),
            "cpu_s": float(np.mean(cpu)) if cpu else None,
            "env_steps": float(np.mean([r["env_steps"] for r in runs])),
            "shipped": None,
        }
        if shipped and len({r["test"]["n"] for r in runs}) == 1:
            score = shipped_score(method, n, task, runs[0]["test"]["n"])
            if score is not None:
                row["shipped"] = {**score, "rank": _rank(score["successes"], per_seed), "of": len(runs) + 1}
        rows.append(row)
    return rows


def improvements(groups: dict[tuple, list]) -> list[dict]:
    """P(a run of X beats a run of Y) for every two methods on the same (N, task)."""
    cells: dict[tuple, dict] = {}
    for (method, n, task), runs in groups.items():
        cells.setdefault((n, task), {})[method] = [_rate(r) for r in runs]
    rows = []
    for (n, task), by_method in sorted(cells.items()):
        for x, y in itertools.combinations(sorted(by_method), 2):
            rows.append(
                {
                    "n_robots": n,
                    "task": task,
                    "x": x,
                    "y": y,
                    "seeds": [len(by_method[x]), len(by_method[y])],
                    **intervals.improvement(by_method[x], by_method[y]),
                }
            )
    return rows


def profiles(groups: dict[tuple, list]) -> list[dict]:
    """The performance profile of every (method, N) that ran on two tasks or more."""
    by_team: dict[tuple, dict] = {}
    for (method, n, task), runs in groups.items():
        by_team.setdefault((method, n), {})[task] = [_rate(r) for r in runs]
    return [
        {"method": method, "n_robots": n, **intervals.profile(dict(sorted(tasks.items())))}
        for (method, n), tasks in sorted(by_team.items())
        if len(tasks) >= 2
    ]


def sweep_command(groups: dict[tuple, list]) -> str:
    """The ``cable-mj sweep`` command that makes these runs: every method, team, task and
    seed count they cover, and their budget."""
    runs = [r for rs in groups.values() for r in rs]

    def values(key):
        return " ".join(map(str, sorted({r["spec"][key] for r in runs})))

    budget = "/".join(sorted({r["config"]["budget"] for r in runs}))
    return (
        f"cable-mj sweep --methods {values('method')} --robots {values('n_robots')} --tasks {values('task')} "
        f"--seeds {max(r['spec']['seed'] for r in runs) + 1} --budget {budget}"
    )


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def markdown(command: str, rows: list[dict], pairs: list[dict], left_out: tuple | list = ()) -> str:
    lines = [
        f"Finished runs of `{command}`. A training run (seed) is one sample: IQM of the per-seed strict "
        f"success rates with a stratified-bootstrap 95 % interval over seeds (rliable, {intervals.REPS} "
        f"resamples, seed {intervals.BOOTSTRAP_SEED}); per-seed successes beside it, then the count pooled "
        "over seeds x test episodes with its Wilson interval (narrower than the spread between seeds). "
        "Shipped: the shipped controller for the cell on the same episodes, and its rank among the seeds "
        "(1 = best; ties share the better rank). Training cost per run, mean over seeds.",
        "",
        "| method | N | task | seeds | IQM success % (95 % CI) | per seed | pooled (Wilson 95 %) | shipped "
        "(rank) | arrival mean (s) | train wall (s) | train CPU (s) | env-steps |",
        "|" + "---|" * 12,
    ]
    for r in rows:
        cpu = "—" if r["cpu_s"] is None else f"{r['cpu_s']:.0f}"
        arrival = "—" if r["mean_arrival_s"] is None else f"{r['mean_arrival_s']:.2f}"
        s = r["shipped"]
        shipped = "—" if s is None else f"{s['successes']}/{s['n']} ({s['rank']} of {s['of']})"
        interval = (
            f"({_pct(r['iqm']['low'])}-{_pct(r['iqm']['high'])})" if r["seeds"] > 1 else "(one seed: no interval)"
        )
        lines.append(
            f"| {r['method']} | {r['n_robots']} | {r['task']} | {r['seeds']} | {_pct(r['iqm']['iqm'])} "
            f"{interval} | {' '.join(map(str, r['per_seed']))} | "
            f"{r['successes']}/{r['n']} ({_pct(r['wilson_low'])}-{_pct(r['wilson_high'])}) | {shipped} | "
            f"{arrival} | {r['wall_s']:.0f} | {cpu} | {r['env_steps'] / 1e6:.2f} M |"
        )
    if pairs:
        lines += [
            "",
            "Probability of improvement: P(a run of X scores higher than a run of Y on the same test "
            "episodes; ties count half), 95 % bootstrap interval over seeds.",
            "",
            "| N | task | X | Y | seeds (X, Y) | P(X > Y) (95 % CI) |",
            "|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {p['n_robots']} | {p['task']} | {p['x']} | {p['y']} | {p['seeds'][0]}, {p['seeds'][1]} | "
            f"{p['probability']:.2f} ({p['low']:.2f}-{p['high']:.2f}) |"
            for p in pairs
        ]
    if left_out:
        lines += ["", f"Left out ({len(left_out)} run folders that do not check out):", ""]
        lines += [f"- {folder}: {why}" for folder, why in left_out]
    return "\n".join(lines) + "\n"


def _csv(fields: tuple[str, ...], rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def tidy(groups: dict[tuple, list]) -> dict[str, str]:
    """The three tidy tables (CSV text by file name): episodes, seeds, curves."""
    episodes, seeds, curves = [], [], []
    for (method, n, task), runs in sorted(groups.items()):
        for run in runs:
            key = {"method": method, "n_robots": n, "task": task, "seed": run["spec"]["seed"]}
            test = run["test"]
            seeds.append(
                {
                    **key,
                    "successes": test["successes"],
                    "n": test["n"],
                    "success_rate": _rate(run),
                    "mean_arrival_s": test["mean_arrival_s"],
                    "mean_cost": test["mean_cost"],
                    "env_steps": run["env_steps"],
                    "train_wall_s": run["wall_s"],
                    "train_cpu_s": run["cpu_s"],
                    "commit": run["config"]["commit"],
                    "budget": run["config"]["budget"],
                }
            )
            for k, point in enumerate(run["curve"]):
                curves.append(
                    {
                        **key,
                        "point": k,
                        "env_steps": point["env_steps"],
                        "wall_s": point["wall_s"],
                        "validation_success": point["success"],
                    }
                )
            for k, e in enumerate(run["episodes"] or []):
                episodes.append(
                    {
                        **key,
                        "episode": k,
                        "target_x": e["target"][0],
                        "target_y": e["target"][1],
                        **{f: e[f] for f in EPISODE_FIELDS[7:]},
                    }
                )
    return {
        "episodes.csv": _csv(EPISODE_FIELDS, episodes),
        "seeds.csv": _csv(SEED_FIELDS, seeds),
        "curves.csv": _csv(CURVE_FIELDS, curves),
    }


def report(out: str | Path, to: str | Path | None = None, shipped: bool = True) -> dict:
    """Everything of the module docstring for the finished runs under ``out``, written to ``to``
    (default ``out``); ``shipped`` False skips scoring the shipped controllers."""
    out = Path(out)
    to = out if to is None else Path(to)
    outputs = {name: OutputFile(to / name, "report") for name in REPORT_FILES}  # checked before any work
    groups, left_out = load_runs(out)
    rows, pairs, profile_rows = summary_rows(groups, shipped), improvements(groups), profiles(groups)
    command = sweep_command(groups)
    text = markdown(command, rows, pairs, left_out)
    with claim(*outputs.values()):
        outputs["sweep.md"].write_text(text)
        outputs["sweep.json"].write_text(
            json.dumps(
                {
                    "command": command,
                    "rows": rows,
                    "improvement": pairs,
                    "profiles": profile_rows,
                    "bootstrap": {"reps": intervals.REPS, "seed": intervals.BOOTSTRAP_SEED},
                    "left_out": [{"folder": f, "reason": w} for f, w in left_out],
                },
                indent=1,
            )
            + "\n"
        )
        for name, table in tidy(groups).items():
            outputs[name].write_text(table)
        _curves(outputs["fig_curves.png"], groups)
        if profile_rows:
            _profiles_figure(outputs["fig_profiles.png"], profile_rows)
    return {"rows": rows, "improvement": pairs, "profiles": profile_rows, "text": text, "left_out": left_out}


def _curves(png: OutputFile, groups: dict) -> None:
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
    with png.staged() as path:
        fig.savefig(path, dpi=90)


def _profiles_figure(png: OutputFile, rows: list[dict]) -> None:
    """Performance profiles: the share of (run, task) scores above tau, with 95 % bands."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    for k, r in enumerate(rows):
        ax.plot(r["tau"], r["fraction"], color=f"C{k % 10}", label=f"{r['method']} N={r['n_robots']}")
        ax.fill_between(r["tau"], r["low"], r["high"], color=f"C{k % 10}", alpha=0.2)
    ax.set_xlabel("strict success rate tau")
    ax.set_ylabel("fraction of runs x tasks above tau")
    ax.set_title("performance profiles over " + ", ".join(sorted({t for r in rows for t in r["tasks"]})), fontsize=8)
    ax.legend(fontsize=7)
    with png.staged() as path:
        fig.savefig(path, dpi=90)
