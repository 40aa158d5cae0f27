"""The study: the paper's comparison table from the shipped controllers, then past the papers.

``run_study`` scores every method on the 100 test targets per team size (on the twin, with the
paper's two methods also in MuJoCo beside it: the agreement check): the
hand-written baseline, the GA's knowledge seed, the trained controllers and the centralised
oracle, with the papers' numbers beside ours and the effort each spends; then the
difficulty ladder (every method on every level of :mod:`cable_mj.envs.tasks`, arrival as a ratio to
the oracle's), what the training runs learned (their learning curves, the GA against its
seed), and what the papers claim but do not measure: one shared controller for any team and
irregular layouts, robots that fail, sensor noise and model error. Each part is a function
``part(config, bar) -> rows`` (:data:`PARTS`) and each section of ``study.md`` a function
``section(config, results) -> markdown lines`` (:data:`SECTIONS`), so a part is added in two
places. Everything is regenerated from the shipped controllers by one command, training
nothing; ``study.md`` holds no wall-clock figure of this run, so the same seed gives the same
file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fnmatch
import json
import os
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from cable_mj import methods
from cable_mj.envs.rollout import dead_mask, run_episodes, summarize
from cable_mj.envs.target_sets import irregular_scenarios, scenario_set
from cable_mj.envs.tasks import LADDER, get_task, standard_episodes
from cable_mj.errors import CableMJError
from cable_mj.gl import check_rendering
from cable_mj.io.controller_files import SHIPPED_DIR, read_controller
from cable_mj.io.outputs import OutputDir, claim
from cable_mj.methods import load_policy
from cable_mj.methods.training import METADATA_SCHEMA, training_summary
from cable_mj.physics.params import CableParams
from cable_mj.reports import faults as scorecard
from cable_mj.reports import ladder, physics_map, tracking


def label(row: str) -> str:
    """A method's or a ladder row's name in the tables ("gfs-shared@reach-random" too)."""
    method, _, trained_on = row.partition("@")
    name = methods.get(method).title
    return f"{name}, trained on {trained_on}" if trained_on else name


#: What the papers report, as printed, keyed by (method, N).
PAPERS = {
    ("gfs", 3): "100/100 (IJAIA), 100/100 (Robotica)",
    ("gfs", 5): "88/100 (IJAIA), 85/100 (Robotica)",
    ("qlearn", 3): "100/100 (IJAIA)",
    ("qlearn", 5): "82/100 (IJAIA)",
    ("gfs-shared", 3): "100% arrive, 13.7 / 18.0 s (Frontiers)",
    ("gfs-shared", 5): "100% arrive, 9.7 / 16.9 s (Frontiers)",
    ("gfs-shared", 10): "100% arrive (Frontiers)",
    ("gfs-shared", 25): "100% arrive (Frontiers)",
}


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """What the study runs. The defaults are the full study ``make demo`` runs; ``QUICK`` is the
    reduced one the reproducibility test runs."""

    teams: tuple[int, ...] = (3, 5)
    #: The methods of the figures, videos and the robustness parts.
    methods: tuple[str, ...] = ("gfs", "qlearn")
    #: The rows of the comparison and the ladder (methods, METHOD@TASK; cable_mj.reports.ladder).
    ladder_methods: tuple[str, ...] = ladder.METHODS
    n_test: int = 100
    #: Backend of the comparison: the twin (tested equal to MuJoCo, 7x faster); ``mujoco``
    #: (``cable-mj study --backend mujoco``) scores every row in MuJoCo, about 4 more CPU-minutes.
    backend: str = "twin"
    #: The agreement check: these methods on the comparison's test targets in MuJoCo and on the twin.
    mujoco_methods: tuple[str, ...] = ("gfs", "qlearn")
    #: The ladder's levels past the paper's task (whose column is the comparison, on the main
    #: backend), on the sweep backend.
    ladder_levels: tuple[str, ...] = tuple(t for t in LADDER if t != "reach")
    #: Also study the one shared controller (``gfs-shared``) in every part below.
    shared: bool = True
    #: The controllers that serve any team size, studied on every team below.
    shared_methods: tuple[str, ...] = ("gfs-shared", "ppo-shared")
    #: Team sizes for the shared controllers past ``teams`` (whose rows are the comparison's), on
    #: the sweep backend: regular teams, then random irregular layouts. Up to 100 robots, in
    #: MuJoCo: ``cable-mj scale`` (at N = 100 the study's largest part; the README quotes scale's).
    shared_teams: tuple[int, ...] = (10, 25)
    irregular_teams: tuple[int, ...] = (3, 5, 8)
    #: Moving targets (task ``track``, sweep backend): these methods on the standard test paths.
    track_methods: tuple[str, ...] = tracking.METHODS
    #: Fault tolerance: team sizes where each robot in turn gets a dead motor (0 V).
    fault_teams: tuple[int, ...] = (5,)
    #: Sensor noise: standard deviation of Gaussian noise on each scaled input (range [-1, 1]).
    noise_levels: tuple[float, ...] = (0.0, 0.02, 0.05, 0.1)
    #: Model error: (parameter, factor) pairs the controllers never saw in training.
    model_errors: tuple[tuple[str, float], ...] = (("stiffness", 0.8), ("stiffness", 1.2), ("mass", 0.8), ("mass", 1.2))
    #: Backend of the extra sweeps (thousands of episodes): the twin, proven equal to MuJoCo.
    sweep_backend: str = "twin"
    #: The fault scorecard (cable_mj.reports.faults): team sizes, the methods it scores, the methods it pairs.
    scorecard_teams: tuple[int, ...] = (5,)
    scorecard_methods: tuple[str, ...] = scorecard.METHODS
    mixed_methods: tuple[str, ...] = scorecard.METHODS
    #: Where in reach-random each method fails (cable_mj.reports.physics_map): these rows, teams,
    #: grid points per axis (mass x motor speed) and test targets per cell.
    physics_map_methods: tuple[str, ...] = physics_map.default_rows()
    physics_map_teams: tuple[int, ...] = (5,)
    physics_map_points: int = 6
    physics_map_targets: int = 20
    #: Filmed on the heavy, fast-motored reach-random test episode (:func:`hard_episode`) at each video team.
    hard_video_methods: tuple[str, ...] = ("bound-adaptive", "student")
    #: Team sizes filmed (every method of ``methods``, one test episode each).
    video_teams: tuple[int, ...] = (5,)
    seed: int = 0
    #: The command that regenerates this study (printed in ``study.md``).
    command: str = "cable-mj study   # or: make demo"


QUICK = StudyConfig(
    n_test=8,
    shared_teams=(10,),
    irregular_teams=(4,),
    fault_teams=(5,),
    noise_levels=(0.0, 0.05),
    track_methods=("baseline", "gfs-shared"),
    model_errors=(("stiffness", 1.2),),
    mujoco_methods=("gfs",),
    video_teams=(),
    ladder_levels=("reach-heavy",),
    scorecard_teams=(3,),
    scorecard_methods=("baseline", "gfs-shared"),
    mixed_methods=("baseline", "gfs-shared"),
    physics_map_methods=("baseline", "oracle"),
    physics_map_teams=(3,),
    physics_map_points=2,
    physics_map_targets=2,
    command="cable-mj study --quick",
)


def _extra_methods(config: StudyConfig) -> list[str]:
    """The shared controller of the robustness parts (the GFS, whose paper studied it)."""
    return ["gfs-shared"] if config.shared else []


def _training_info(row: str, n: int) -> dict:
    """Training scenarios and wall time from the metadata of the controller a row runs on reach."""
    name, _ = ladder.cell_controller(row, "reach", n)
    return {} if name is None else training_summary(read_controller(SHIPPED_DIR / name).get("metadata", {}))


def _score(params, policy, targets, backend, **kwargs) -> dict:
    return summarize(run_episodes(params, policy, targets, backend=backend, **kwargs))


def _cell(row: dict) -> dict:
    """A ladder cell without this run's timings (study.md and study.json stay reproducible)."""
    return {k: v for k, v in row.items() if k not in ("wall_s", "cpu_s")}


def comparison(config: StudyConfig, bar) -> list[dict]:
    """The comparison table, the ladder's ``reach`` column: every row and team size on the test
    targets, main backend."""
    rows = []
    for n in config.teams:
        for row in config.ladder_methods:
            rows.append(
                {
                    **_cell(ladder.measure(row, "reach", n, config.backend, config.n_test, arrival_times=True)),
                    **_training_info(row, n),
                }
            )
            bar.update()
    return rows


def mujoco_check(config: StudyConfig, bar) -> list[dict]:
    """The twin against MuJoCo where the papers measured: each method of ``mujoco_methods`` on
    the comparison's test targets, run on both."""
    rows = []
    for n in config.teams:
        params = CableParams(n_robots=n)
        targets = scenario_set(params, "test", config.n_test)
        for method in config.mujoco_methods:
            policy = load_policy(method, params)
            scores = {backend: _score(params, policy, targets, backend) for backend in ("twin", "mujoco")}
            rows.append({"method": method, "n_robots": n, "n": len(targets), **scores})
            bar.update()
    return rows


def ladder_part(config: StudyConfig, bar) -> list[dict]:
    """Every ladder row on the levels past reach and every team (:func:`cable_mj.reports.ladder.ladder`),
    sweep backend."""
    rows = []
    for n in config.teams:
        rows += ladder.ladder(
            config.ladder_methods, config.ladder_levels, (n,), config.sweep_backend, count=config.n_test, progress=False
        )
        bar.update()
    return [_cell(r) for r in rows]


def shipped_training() -> list[dict]:
    """Every shipped controller's training record: file, method, task, team, the command that
    trained it, cost, the GA's pick against its knowledge seed, and its learning curve."""
    rows = []
    for path in sorted(SHIPPED_DIR.glob("*.json")):
        doc = read_controller(path)
        meta = doc.get("metadata", {})
        if meta.get("schema") != METADATA_SCHEMA:  # older GA / Q-learning files and PPO's own metadata
            best = meta.get("validation") if isinstance(meta.get("validation"), dict) else {}
            result = (
                {
                    "validation_successes": f"{best['successes']}/{best['of']}",
                    "picked_generation": (  # PPO picks an update, the student an iteration
                        f"update {meta['picked_update']}"
                        if "picked_update" in meta
                        else f"iteration {meta.get('picked_iteration')}"
                    ),
                }
                if "successes" in best
                else {}
            )
            rows.append(
                {
                    "file": path.name,
                    "kind": doc["kind"],
                    "n_robots": doc.get("n_robots"),
                    "task": meta.get("task", "reach"),
                    "command": meta.get("command"),
                    "learning_curve": None,
                    "result": result,
                    **training_summary(meta),
                }
            )
            continue
        rows.append(
            {
                "file": path.name,
                "kind": doc["kind"],
                "n_robots": doc.get("n_robots"),
                "task": meta.get("task", "reach"),
                "command": meta.get("command"),
                "load_average": meta.get("load_average"),
                "result": meta.get("result", {}),
                "learning_curve": meta.get("learning_curve"),
                **training_summary(meta),
            }
        )
    return rows


def training_part(config: StudyConfig, bar) -> list[dict]:
    """The shipped controllers' training records (read from their files: nothing runs)."""
    rows = shipped_training()
    bar.update()
    return rows


def shared_controller(config: StudyConfig, bar) -> list[dict]:
    """The controllers that serve any team on regular teams past the comparison's, then on
    random irregular layouts (sweep backend)."""
    cases = [("regular", n) for n in config.shared_teams] + [("irregular", n) for n in config.irregular_teams]
    backend = config.sweep_backend
    rows = []
    for layout, n in cases:
        if layout == "regular":
            params, layouts = CableParams(n_robots=n), None
            targets = scenario_set(params, "test", config.n_test)
        else:
            layouts, targets = irregular_scenarios(n, config.n_test, config.seed)
            params = CableParams(robot_positions=tuple(map(tuple, layouts[0])))
        for method in config.shared_methods:
            rows.append(
                {
                    "method": method,
                    "layout": layout,
                    "n_robots": n,
                    "backend": backend,
                    **_score(params, load_policy(method, params), targets, backend, layouts=layouts),
                }
            )
            bar.update()
    return rows


def track_part(config: StudyConfig, bar) -> list[dict]:
    """Moving targets: every track method on the standard test paths (sweep backend)."""
    rows = []
    for n in config.teams:
        params = CableParams(n_robots=n)
        for method in config.track_methods:
            rows.append(
                {
                    "method": method,
                    "n_robots": n,
                    "backend": config.sweep_backend,
                    **tracking.evaluate(
                        params, load_policy(method, params), config.n_test, backend=config.sweep_backend
                    ),
                }
            )
            bar.update()
    return rows


def fault_tolerance(config: StudyConfig, bar) -> list[dict]:
    """Each robot in turn has a dead motor (0 V all episode): successes over the test targets."""
    rows = []
    for n in config.fault_teams:
        params = CableParams(n_robots=n)
        targets = scenario_set(params, "test", config.n_test)
        methods = _extra_methods(config) + [m for m in config.methods if n in config.teams]
        for method in methods:
            policy = load_policy(method, params)
            per_robot = []
            for dead in range(n):
                mask = dead_mask(n, [dead], len(targets))
                per_robot.append(_score(params, policy, targets, config.sweep_backend, dead=mask)["successes"])
            healthy = _score(params, policy, targets, config.sweep_backend)["successes"]
            rows.append(
                {
                    "method": method,
                    "n_robots": n,
                    "n": len(targets),
                    "healthy": healthy,
                    "dead_robot_successes": per_robot,
                    "mean": float(np.mean(per_robot)),
                    "worst": int(np.min(per_robot)),
                    "best": int(np.max(per_robot)),
                }
            )
            bar.update()
    return rows


def robustness(config: StudyConfig, bar) -> dict:
    """Successes under sensor noise and under model error the controllers never trained on."""
    noise, model = [], []
    for n in config.teams:
        nominal = CableParams(n_robots=n)
        targets = scenario_set(nominal, "test", config.n_test)
        for method in list(config.methods) + _extra_methods(config):
            policy = load_policy(method, nominal)
            for k, sigma in enumerate(config.noise_levels):
                noise.append(
                    {
                        "method": method,
                        "n_robots": n,
                        "sigma": sigma,
                        **_score(nominal, policy, targets, config.sweep_backend, noise=sigma, seed=config.seed + k),
                    }
                )
            for name, factor in config.model_errors:
                actual = nominal.replace(**{name: getattr(nominal, name) * factor})
                model.append(
                    {
                        "method": method,
                        "n_robots": n,
                        "parameter": name,
                        "factor": factor,
                        **_score(actual, policy, targets, config.sweep_backend),
                    }
                )
            bar.update()
    return {"noise": noise, "model": model}


# -- report ------------------------------------------------------------------------------------


def _fmt(value, digits: int = 2, scale: float = 1.0) -> str:
    return "—" if value is None else f"{value * scale:.{digits}f}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _over_seeds(seeds: dict, method: str, n: int) -> str:
    """The recipe's success over training seeds, from the study's sweep report, or a dash."""
    r = seeds.get((method, n))
    if r is None:
        return "—"
    if r["seeds"] == 1:
        return f"{100 * r['iqm']['iqm']:.1f} %, one seed (no interval)"
    return (
        f"{100 * r['iqm']['iqm']:.1f} % ({100 * r['iqm']['low']:.1f}-{100 * r['iqm']['high']:.1f}), {r['seeds']} seeds"
    )


def comparison_table(rows: list[dict], sweep: dict | None = None) -> str:
    """The comparison; with the study's sweep report, each learned recipe's IQM success over its
    training seeds (95 % bootstrap interval) beside the shipped file's."""
    seeds = {
        (r["method"], r["n_robots"]): r
        for r in (sweep or {}).get("rows", [])
        if r.get("task") == "reach" and "iqm" in r
    }
    header = [
        "method",
        "N",
        "success",
        "arrive",
        "arrival mean / max (s)",
        "mean cost (Eqn 2)",
        "SSE mean / max (cm)",
        "energy (J)",
        "mean abs dV (V)",
        "ripple (V)",
        "train scenarios",
        "train wall / CPU (s)",
        "papers (success)",
    ] + (["recipe over seeds (IQM, 95 % CI)"] if seeds else [])
    body = [
        [
            label(r["method"]),
            str(r["n_robots"]),
            f"{r['successes']}/{r['n']}",
            f"{r['arrivals']}/{r['n']}",
            f"{_fmt(r['mean_arrival_s'])} / {_fmt(r['max_arrival_s'])}",
            _fmt(r["mean_cost"]),
            f"{_fmt(r['mean_sse_m'], 2, 100)} / {_fmt(r['max_sse_m'], 2, 100)}",
            _fmt(r["mean_energy_j"], 0),
            _fmt(r["mean_abs_dv_v"], 3),
            _fmt(r["mean_ripple_v"], 3),
            str(r.get("train_scenarios") or "—"),
            f"{_fmt(r.get('train_wall_s'), 0)} / {_fmt(r.get('train_cpu_s'), 0)}",
            PAPERS.get((r["method"], r["n_robots"]), "—"),
        ]
        + ([_over_seeds(seeds, r["method"], r["n_robots"])] if seeds else [])
        for r in rows
    ]
    return _table(header, body)


def header_section(config: StudyConfig, results: dict) -> list[str]:
    return [
        "# cable_mj study",
        "",
        f"Regenerate with `{config.command}` from the shipped controllers. "
        f"Success is strict (docs/protocol.md): no cable broke and the object stayed within 2 cm of the target for the "
        f"whole last 1 s of the 20 s episode; the papers counted arrival. Main table: {config.n_test} test targets "
        f"per team size, backend `{config.backend}`; the sweeps below run on `{config.sweep_backend}` "
        f"(the analytic twin, tested equal to MuJoCo; the paper's methods run in both below the main table).",
        "",
    ]


def comparison_section(config: StudyConfig, results: dict) -> list[str]:
    return [
        "## The paper's comparison",
        "",
        "Every method on the paper's task (`reach`): the hand-written distance servo, the GA's knowledge seed "
        "(the hand-written fuzzy system every GA run starts from), the trained controllers, and the centralised "
        "oracle (full state and the model; the one controller that is not decentralised). Effort: electrical "
        "energy over the episode, mean |ΔV| per control period, and the RMS voltage ripple over the last second.",
        "",
        comparison_table(results["comparison"], results.get("sweep")),
        "",
        "![GFS vs Q-learning, 3 robots](fig_episode_n3.png) ![GFS vs Q-learning, 5 robots](fig_episode_n5.png)",
        "",
        "![distributions](fig_distributions.png)",
        "",
    ]


def mujoco_section(config: StudyConfig, results: dict) -> list[str]:
    def pair(r: dict, key: str, digits: int | None = None) -> str:
        twin, mj = r["twin"][key], r["mujoco"][key]
        return f"{twin} / {mj}" if digits is None else f"{_fmt(twin, digits)} / {_fmt(mj, digits)}"

    return [
        "## The twin against MuJoCo",
        "",
        f"The comparison above runs on `{config.backend}`. The twin steps the same equations as MuJoCo's "
        "`implicitfast` (equal to 1e-9 per step, `cable-mj crosscheck`); here the paper's methods run on the "
        "same test targets in both, closed loop, where a chattering controller can turn a last-bit difference "
        "into a different path. `cable-mj study --backend mujoco` runs every row in MuJoCo.",
        "",
        _table(
            ["method", "N", "success twin / MuJoCo", "arrive twin / MuJoCo", "mean arrival (s)", "mean cost"],
            [
                [
                    label(r["method"]),
                    str(r["n_robots"]),
                    pair(r, "successes"),
                    pair(r, "arrivals"),
                    pair(r, "mean_arrival_s", 3),
                    pair(r, "mean_cost", 4),
                ]
                for r in results["mujoco"]
            ],
        ),
        "",
    ]


def ladder_section(config: StudyConfig, results: dict) -> list[str]:
    rows = [{k: v for k, v in r.items() if k != "arrival_times"} for r in results["comparison"]] + results["ladder"]
    papers = {m: " / ".join(PAPERS.get((m, n), "—") for n in config.teams) for m in methods.names()}
    parts = [
        "## The difficulty ladder",
        "",
        "Every method on every level (`src/cable_mj/envs/tasks.py` says why each level's numbers are physically "
        f"plausible for a cable-and-spool robot), on each level's {config.n_test} standard test episodes (its "
        "targets and seeded per-episode draws of physics, delay and noise): `reach` is the comparison above "
        f"(backend `{config.backend}`), the other levels run on `{config.sweep_backend}`. A learned row runs the "
        "controller trained on that level; a `trained on reach-random` row runs the one domain-randomised "
        "controller on every level. Cells: strict successes (mean arrival s, x the oracle's mean arrival). "
        "The same table on the twin alone: `cable-mj ladder`.",
        "",
    ]
    for n, success, effort in ladder.tables(rows, {m: label(m) for m in config.ladder_methods}):
        parts += [
            f"**N = {n}**: strict successes",
            "",
            success,
            "",
            f"**N = {n}**: effort, energy J / mean abs dV V / ripple V",
            "",
            effort,
            "",
        ]
    if any(ladder.mark(r) for r in rows):
        parts += [ladder.LEGEND, ""]
    parts += [
        "The papers report the paper's task only (`reach`, N = "
        + " / ".join(map(str, config.teams))
        + "): "
        + "; ".join(
            f"{label(m)} {papers[m]}" for m in methods.names() if m in config.ladder_methods and papers[m].strip(" /—")
        )
        + ".",
        "",
    ]
    return parts


def _training_row(r: dict) -> list[str]:
    res = r["result"]
    seed = res.get("seed") or {}
    learned = (
        f"{res.get('validation_successes', '—')} ({_fmt(res.get('validation_arrival_s'))} s)"
        if "validation_successes" in res
        else "—"
    )
    versus = f"{seed['validation_successes']} ({_fmt(seed.get('validation_arrival_s'))} s)" if seed else "—"
    return [
        r["file"],
        r["task"],
        learned,
        versus,
        str(res.get("picked_generation", "—")),
        f"{_fmt(r.get('train_wall_s'), 0)} / {_fmt(r.get('train_cpu_s'), 0)}",
        "—" if not r.get("load_average") else f"{r['load_average'][-1]:.1f}",
        f"`{r['command']}`" if r.get("command") else "—",
    ]


def training_section(config: StudyConfig, results: dict) -> list[str]:
    rows = results["training"]
    curves = [r for r in rows if r.get("learning_curve")]
    parts = [
        "## What the training runs learned",
        "",
        "Every shipped controller, from its metadata: validation strict successes and mean arrival of the "
        "controller shipped (for a GA run: the generation picked) and of the GA's knowledge seed on the same "
        "validation episodes, training wall / CPU time, the 15-minute load average at the end (two cores, "
        "shared), and the command that trained it. The GA minimises Eqn 2 plus the share of the episode "
        "outside the 2 cm radius (x 2), a failed strict success (1) and the mean |ΔV| per period (x 0.05 "
        "per V; `src/cable_mj/methods/objective.py`); Q-learning's reward is Eqn 3 (the same outside term per period is "
        "an option, off by default: it made Q-learning learn less). Files without a learning curve predate it.",
        "",
        _table(
            [
                "file",
                "task",
                "validation (arrival)",
                "knowledge seed (arrival)",
                "picked generation",
                "train wall / CPU (s)",
                "load",
                "command",
            ],
            [_training_row(r) for r in rows],
        ),
        "",
    ]
    if curves:
        parts += ["![learning curves](fig_learning_curves.png)", ""]
    return parts


def shared_section(config: StudyConfig, results: dict) -> list[str]:
    compared = [
        {**r, "layout": "regular", "backend": config.backend}
        for r in results["comparison"]
        if r["method"] in config.shared_methods
    ]
    rows = sorted(compared, key=lambda r: r["n_robots"]) + results["shared"]
    return [
        "## One shared controller for any team (Frontiers)",
        "",
        f"The controllers that serve any team size, on the test targets of regular teams up to "
        f"{max(config.shared_teams, default=max(config.teams))} robots and on random irregular layouts (up to 100 "
        "robots, in MuJoCo: `cable-mj scale`). Effort columns as in the comparison.",
        "",
        _table(
            [
                "method",
                "layout",
                "N",
                "backend",
                "success",
                "arrive",
                "arrival mean / max (s)",
                "SSE max (cm)",
                "mean abs dV (V)",
                "paper",
            ],
            [
                [
                    label(r["method"]),
                    r["layout"],
                    str(r["n_robots"]),
                    r["backend"],
                    f"{r['successes']}/{r['n']}",
                    f"{r['arrivals']}/{r['n']}",
                    f"{_fmt(r['mean_arrival_s'])} / {_fmt(r['max_arrival_s'])}",
                    _fmt(r["max_sse_m"], 2, 100),
                    _fmt(r["mean_abs_dv_v"], 3),
                    PAPERS.get((r["method"], r["n_robots"]), "—") if r["layout"] == "regular" else "—",
                ]
                for r in rows
            ],
        ),
        "",
        "Irregular layouts: robots at random bearings and 0.4-0.6 m from the origin, one layout and "
        "one target per episode. The largest teams in MuJoCo: `cable-mj scale`.",
        "",
    ]


def track_section(config: StudyConfig, results: dict) -> list[str]:
    rows = [{**r, "method": label(r["method"])} for r in results["track"]]
    return [
        "## Moving targets (task `track`)",
        "",
        f"The target runs along a circle, a figure-eight or random waypoints at 20-80 % of the motors' speed "
        f"limit; the robots see only the object and where the target is now. Tracking error after a 5 s "
        f"settle, {config.n_test} standard test paths per team, backend `{config.sweep_backend}`; every "
        "controller here was trained on still targets. Videos: `cable-mj tracking`.",
        "",
        tracking.table(rows),
        "",
    ]


def sweep_section(config: StudyConfig, results: dict) -> list[str]:
    """The multi-seed table of the sweep whose report sits in the study's ``sweep/`` folder
    (``cable-mj sweep-report RUNS --out renders/sweep``), when there is one."""
    report = results.get("sweep")
    if not report:
        return []
    return [
        "## Seeds and intervals",
        "",
        f"Every learned method retrained from several seeds (`{report['command']}`, then "
        "`cable-mj sweep-report`): [sweep/sweep.md](sweep/sweep.md), learning curves in "
        "[sweep/fig_curves.png](sweep/fig_curves.png).",
        "",
        report["text"],
        "",
    ]


def faults_section(config: StudyConfig, results: dict) -> list[str]:
    return [
        "## A robot fails (dead motor, 0 V all episode)",
        "",
        _table(
            ["method", "N", "healthy", "one dead: mean", "worst robot", "best robot", "per robot"],
            [
                [
                    label(r["method"]),
                    str(r["n_robots"]),
                    f"{r['healthy']}/{r['n']}",
                    f"{r['mean']:.1f}/{r['n']}",
                    str(r["worst"]),
                    str(r["best"]),
                    " ".join(map(str, r["dead_robot_successes"])),
                ]
                for r in results["faults"]
            ],
        ),
        "",
    ]


def robustness_section(config: StudyConfig, results: dict) -> list[str]:
    noise = results["robustness"]["noise"]
    sigmas = sorted({r["sigma"] for r in noise})
    keys = sorted({(r["method"], r["n_robots"]) for r in noise}, key=lambda k: (k[1], k[0]))
    parts = [
        "## Sensor noise",
        "",
        "Gaussian noise of standard deviation σ on every scaled input (range [-1, 1]; σ = 0.02 is 1 cm "
        "of ρ, 1.8° of φ, 4 mm/s of velocity), drawn independently per robot and step. Successes:",
        "",
        _table(
            ["method", "N"] + [f"σ = {s:g}" for s in sigmas],
            [
                [label(m), str(n)]
                + [
                    str(next(r["successes"] for r in noise if (r["method"], r["n_robots"], r["sigma"]) == (m, n, s)))
                    for s in sigmas
                ]
                for m, n in keys
            ],
        ),
        "",
    ]
    model = results["robustness"]["model"]
    errs = [(r["parameter"], r["factor"]) for r in model if (r["method"], r["n_robots"]) == keys[0]]
    parts += [
        "## Model error",
        "",
        "The true cable stiffness or object mass differs from the one trained on. Successes:",
        "",
        _table(
            ["method", "N"] + [f"{p} × {f:g}" for p, f in errs],
            [
                [label(m), str(n)]
                + [
                    str(
                        next(
                            r["successes"]
                            for r in model
                            if (r["method"], r["n_robots"], r["parameter"], r["factor"]) == (m, n, p, f)
                        )
                    )
                    for p, f in errs
                ]
                for m, n in keys
            ],
        ),
        "",
    ]
    return parts


def videos_section(config: StudyConfig, results: dict) -> list[str]:
    if not config.video_teams:
        return []
    return (
        ["## Videos", ""]
        + [f"- [{label(m)}, {n} robots]({m}{n}.mp4)" for n in config.video_teams for m in config.methods]
        + [
            f"- [{label(m)}, {n} robots, reach-random test episode {hard_episode(n)[0]}: a heavy object on fast "
            f"motors, no noise or delay]({m}{n}-hard.mp4)"
            for n in config.video_teams
            for m in config.hard_video_methods
        ]
        + [""]
    )


#: The parts of a study, in order: name -> ``part(config, bar)`` (its results under that name).
PARTS = {
    "comparison": comparison,
    "mujoco": mujoco_check,
    "ladder": ladder_part,
    "training": training_part,
    "shared": shared_controller,
    "track": track_part,
    "faults": fault_tolerance,
    "robustness": robustness,
    "scorecard": scorecard.study_part,
    "physics-map": physics_map.study_part,
}
#: The sections of study.md, in order: (the part whose results it needs, ``section(config, results)``).
SECTIONS = (
    ("comparison", header_section),
    ("comparison", comparison_section),
    ("mujoco", mujoco_section),
    ("ladder", ladder_section),
    ("training", training_section),
    ("sweep", sweep_section),
    ("shared", shared_section),
    ("track", track_section),
    ("faults", faults_section),
    ("robustness", robustness_section),
    ("scorecard", lambda config, results: scorecard.study_section(config, results, label)),
    ("physics-map", lambda config, results: physics_map.study_section(config, results, label)),
    ("comparison", videos_section),
)


def write_report(out: Path, config: StudyConfig, results: dict) -> str:
    """``study.md``: the sections whose parts ran, with the figures and videos they link."""
    text = "\n".join(line for part, section in SECTIONS if part in results for line in section(config, results))
    (out / "study.md").write_text(text)
    return text


def write_media(out: Path, config: StudyConfig) -> None:
    """The paper's Fig. 8/9 (test scenario 0, both methods side by side) and the videos: they
    need the controllers only, not the other parts' results."""
    from cable_mj.reports.plots import episode_figure
    from cable_mj.reports.render import render_video, simulate

    for n in config.teams:
        params = CableParams(n_robots=n)
        target = scenario_set(params, "test", config.n_test)[0]
        trajs = [simulate(params, load_policy(m, params), target) for m in config.methods]
        fig = episode_figure(trajs, [label(m) for m in config.methods], params)
        fig.savefig(out / f"fig_episode_n{n}.png", dpi=90)
        if n in config.video_teams:
            for m, traj in zip(config.methods, trajs):
                still = out / f"still_{m}{n}.png"
                render_video(
                    params, traj, out / f"{m}{n}.mp4", fps=25, width=480, height=360, still=still, still_time=2.0
                )
    write_hard_videos(out, config)


def hard_episode(n_robots: int) -> tuple[int, CableParams, np.ndarray]:
    """The first reach-random test episode with an object over 0.2 kg on motors over 1 m/s (the
    corner of the physics map every learned controller loses), else the first: its index, its
    physics and its target."""
    task = get_task("reach-random")
    targets, draw = standard_episodes(task, task.params(n_robots=n_robots), "test")
    assert draw.physics is not None  # reach-random draws the physics
    hard = [k for k, p in enumerate(draw.physics) if p.mass > 0.2 and p.noload_speed > 1.0]
    k = hard[0] if hard else 0
    return k, draw.physics[k], targets[k]


def write_hard_videos(out: Path, config: StudyConfig) -> None:
    """``<method><n>-hard.mp4``: each of ``hard_video_methods`` on :func:`hard_episode` (its
    physics, without its sensor noise and delay)."""
    from cable_mj.reports.render import render_video, simulate

    for n in config.video_teams:
        k, params, target = hard_episode(n)
        for m in config.hard_video_methods:
            traj = simulate(params, load_policy(m, params, task="reach-random"), target, backend="twin")
            title = f"{m}: {params.mass:.2f} kg on {params.noload_speed:.1f} m/s motors"
            render_video(params, traj, out / f"{m}{n}-hard.mp4", fps=25, width=480, height=360, title=title)


def write_figures(out: Path, config: StudyConfig, results: dict) -> None:
    """The figures of the results: the outcome and arrival distributions, the learning curves of
    the shipped controllers."""
    from matplotlib.figure import Figure

    from cable_mj.reports.plots import learning_curve_figure

    comparison_rows = results["comparison"]
    curves = [
        (f"{r['file']} ({r['task']})", r["learning_curve"])
        for r in results.get("training", [])
        if r.get("learning_curve")
    ]
    if curves:
        learning_curve_figure(curves).savefig(out / "fig_learning_curves.png", dpi=80)
    fig = Figure(figsize=(10, 4), layout="constrained")
    ax_bar, ax_hist = fig.subplots(1, 2)
    names = [f"{r['method']}\nN={r['n_robots']}" for r in comparison_rows]
    ax_bar.bar(names, [r["successes"] for r in comparison_rows], color="tab:green", label="success (strict)")
    ax_bar.bar(
        names,
        [r["arrivals"] - r["successes"] for r in comparison_rows],
        bottom=[r["successes"] for r in comparison_rows],
        color="tab:olive",
        label="arrived, not held",
    )
    ax_bar.set_ylabel(f"episodes of {config.n_test}")
    ax_bar.legend(loc="lower right")
    ax_bar.set_title("outcomes on the test targets")
    for r in comparison_rows:
        if r["method"] not in (*config.methods, "knowledge-seed", "oracle"):
            continue
        times = [t for t in r["arrival_times"] if t is not None]
        ax_hist.hist(
            times,
            bins=np.linspace(0, 20, 41),
            histtype="step",
            label=f"{label(r['method']).split(' (')[0]}, N={r['n_robots']}",
        )
    ax_hist.set_xlabel("arrival time (s)")
    ax_hist.set_ylabel("episodes")
    ax_hist.set_title("arrival times")
    ax_hist.legend()
    fig.savefig(out / "fig_distributions.png", dpi=90)


#: Files a study writes, for a directory written before study.json listed them (``files``).
STUDY_FILES = ("study.md", "study.json", "fig_*.png", "still_*.png", "*.mp4")


def _keep(old_manifest: list[str] | None):
    """Which entries of the old directory a new study carries over: those no study wrote."""

    def keep(name: str) -> bool:
        if old_manifest is not None:
            return name not in old_manifest
        return not any(fnmatch.fnmatch(name, pattern) for pattern in STUDY_FILES)

    return keep


def _old_manifest(directory: Path) -> list[str] | None:
    try:
        files = json.loads((directory / "study.json").read_text()).get("files")
    except (OSError, ValueError, AttributeError, RecursionError):
        return None
    return files if isinstance(files, list) and all(isinstance(f, str) for f in files) else None


def _part_sizes(config: StudyConfig) -> dict[str, int]:
    """How many progress steps each part reports."""
    extra = len(_extra_methods(config))
    return {
        "comparison": len(config.teams) * len(config.ladder_methods),
        "mujoco": len(config.teams) * len(config.mujoco_methods),
        "ladder": len(config.teams),
        "training": 1,
        "track": len(config.teams) * len(config.track_methods),
        "shared": len(config.shared_methods) * (len(config.shared_teams) + len(config.irregular_teams)),
        "faults": sum(extra + len(config.methods) * (n in config.teams) for n in config.fault_teams),
        "robustness": len(config.teams) * (len(config.methods) + extra),
        "scorecard": 2,
        "physics-map": len(config.physics_map_teams) * len(config.physics_map_methods),
    }


def _sweep_report(directory: Path) -> dict | None:
    """The sweep report a study directory carries (``sweep/sweep.md`` and ``sweep.json``, written
    by ``cable-mj sweep-report RUNS --out DIR/sweep``), or None."""
    try:
        text = (directory / "sweep" / "sweep.md").read_text()
        report = json.loads((directory / "sweep" / "sweep.json").read_text())
        command, rows = report["command"], report.get("rows", [])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return {"text": text.strip(), "command": command, "rows": rows}


#: The order the two processes take the jobs in, longest first (greedy list scheduling: each
#: takes the next when it is free); a job is a part or ``media`` (the episode figures and videos).
JOB_ORDER = (
    "scorecard",
    "shared",
    "mujoco",
    "ladder",
    "physics-map",
    "robustness",
    "media",
    "comparison",
    "faults",
    "track",
)


def _job_rank(name: str) -> int:
    return JOB_ORDER.index(name) if name in JOB_ORDER else len(JOB_ORDER)


#: The media a part writes from its own results, in the same job: ``media(stage, config, results)``.
PART_MEDIA = {
    "scorecard": lambda stage, config, results: scorecard.write_media(stage, config, results, label),
    "physics-map": lambda stage, config, results: physics_map.write_media(stage, config, results, label),
}


def _run_job(name: str, config: StudyConfig, stage: Path, figures: bool, bar=None):
    """One job wherever it runs: a part's results, with its media (:data:`PART_MEDIA`) written into
    ``stage``, or the episode media; and its wall time."""
    began = time.perf_counter()
    result: Any = None
    if name == "media":
        write_media(stage, config)
    else:
        result = PARTS[name](config, bar or tqdm(disable=True))
        if figures and name in PART_MEDIA:
            PART_MEDIA[name](stage, config, result)
    return result, round(time.perf_counter() - began, 2)


def _run_jobs(names: list[str], pools: list, submit_args, on_done) -> dict:
    """Greedy list scheduling over the worker ``pools`` (one process each): each takes the next
    job of ``names`` when it is free (``pool.submit(*submit_args(name))``), ``on_done(name)`` as
    each ends. Returns name -> what its job returned (a job's error is raised here)."""
    todo, lock, futures = list(names), threading.Lock(), {}
    chains = [threading.Event() for _ in pools]

    def feed(pool, finished: threading.Event, ended: str | None = None) -> None:
        if ended is not None:
            on_done(ended)
        with lock:
            name = todo.pop(0) if todo else None
        if name is None:
            finished.set()
            return
        try:
            futures[name] = pool.submit(*submit_args(name))
        except BrokenProcessPool:  # this worker died: the other takes the rest
            with lock:
                todo.insert(0, name)
            finished.set()
            return
        futures[name].add_done_callback(lambda _, name=name: feed(pool, finished, name))

    for pool, finished in zip(pools, chains):
        feed(pool, finished)
    for finished in chains:
        finished.wait()
    try:
        if todo:
            raise BrokenProcessPool(f"{len(todo)} jobs left")
        return {name: futures[name].result() for name in names}
    except BrokenProcessPool as err:
        raise CableMJError(f"a study worker process died ({err}); the previous study is untouched") from None


def run_study(out, config: StudyConfig = StudyConfig(), figures: bool = True, workers: int = 1) -> dict:
    """Run every part, write ``study.md`` / ``study.json`` (and figures, videos) into ``out``
    (a path or an :class:`~cable_mj.io.outputs.OutputDir`). The directory is built beside ``out``
    and swapped in when complete, so a killed study leaves the previous one as it was; files
    in ``out`` that no study writes are carried over. With ``workers`` = 2 two worker processes
    take the jobs (parts, media), each the next in :data:`JOB_ORDER` whenever it is free (each
    part's results are the same wherever it runs)."""
    out = out if isinstance(out, OutputDir) else OutputDir(out, "study directory", marker="study.json")
    for method in config.methods:
        methods.get(method)
    for row in config.ladder_methods:
        ladder.parse_row(row)
    if figures and config.video_teams:
        check_rendering()
    parts = {name: part for name, part in PARTS.items() if config.shared or name != "shared"}
    sizes = _part_sizes(config)
    jobs = sorted([*parts, *(["media"] if figures else [])], key=_job_rank)
    with claim(out):
        keep = _keep(_old_manifest(out.real))
        with (
            out.staged(keep) as stage,
            _pools(workers) as pools,
            tqdm(total=sum(sizes[name] for name in parts), desc="study", unit="part") as bar,
        ):
            start = time.perf_counter()
            if pools:
                ran = _run_jobs(
                    jobs,
                    pools,
                    lambda name: (_run_job, name, config, stage, figures),
                    lambda name: bar.update(sizes.get(name, 0)),
                )
            else:
                ran = {name: _run_job(name, config, stage, figures, bar) for name in jobs}
            results = {name: ran[name][0] for name in parts}  # the parts' order, wherever they ran
            timing = {name: ran[name][1] for name in jobs}
            sweep_report = _sweep_report(out.real)
            if sweep_report:
                results["sweep"] = sweep_report
            if figures:
                write_figures(stage, config, results)
            timing["total"] = round(time.perf_counter() - start, 2)
            write_report(stage, config, results)
            files = sorted({p.name for p in stage.iterdir()} | {"study.json"})
            (stage / "study.json").write_text(
                json.dumps(
                    {"config": dataclasses.asdict(config), "results": results, "wall_s": timing, "files": files},
                    indent=1,
                )
                + "\n"
            )
    return results


def _die_with_parent() -> None:
    """The worker ends when the study's process does (Linux), even when that one is killed."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _environ(env: dict):
    """``os.environ`` with ``env`` inside (a None value: unset), as it was after."""
    before = {key: os.environ.get(key) for key in env}

    def put(values: dict) -> None:
        for key, value in values.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value

    put(env)
    try:
        yield
    finally:
        put(before)


#: Each worker of a 2-process study runs single-threaded: numba's, OpenMP's and BLAS's threads of
#: two busy processes on 2 cores wait on each other (measured: the fault scorecard 1.9x the CPU
#: time for the same wall time with threads). MuJoCo's rollout pool follows NUMBA_NUM_THREADS.
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _pools(workers: int):
    """``workers`` worker processes, one pool each (spawned: the parent's numba and OpenMP threads
    are not forked), or none for 1 (everything runs in this process).

    Each worker keeps its own numba cache (the first the user's, the second ``study-worker``
    under it): two processes compiling the same kernels into one cache race on its index, and a
    cold-cache study crashed on the mixed-up entries (a jump to address 0). A worker is started
    while its environment is set (:data:`WORKER_ENV`, its cache), then this one's is put back."""
    if workers <= 1:
        yield []
        return
    if workers > 2:
        raise CableMJError(f"a study runs in 1 or 2 processes, got workers={workers}")
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "cable_mj")
    caches = [os.environ.get("NUMBA_CACHE_DIR"), os.path.join(base, "study-worker")]
    pools = []
    try:
        for cache in caches[:workers]:
            with _environ({**WORKER_ENV, "NUMBA_CACHE_DIR": cache}):
                pool = ProcessPoolExecutor(
                    max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=_die_with_parent
                )
                pools.append(pool)
                pool.submit(int).result()  # starts the worker now, with this environment
        yield pools
    finally:
        for pool in pools:
            pool.shutdown(wait=True, cancel_futures=True)
