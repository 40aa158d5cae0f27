"""``cable-mj evaluate``: score a method's controller on a task's test episodes (the test protocol of docs/protocol.md).

``--task T`` runs the task's standard test episodes (:func:`cable_mj.envs.tasks.standard_episodes`:
its targets and its seeded per-episode draws of physics, delay and noise, the same every
method meets) with the shipped controller for the method, team and task
(:func:`cable_mj.methods.controller_for`: trained on T, else on reach-random, else on reach;
the file used is printed and recorded); ``--controller`` overrides it. Each episode's drawn
values are in its ``--json`` row (``draw``). ``--targets`` or ``--seed`` replace the episodes'
targets or draws; every draw comes from a stated seed (recorded as ``seed`` and ``noise_seed``),
so the same command gives the same numbers. On ``track`` (a moving target) the tracking figures
of :mod:`cable_mj.reports.tracking` are reported beside the summary.

Past the protocol (issue 23): ``--team`` runs a mixed team (robot i on method c_i's controller,
:mod:`cable_mj.methods.team`), ``--fault`` a standard mid-episode perturbation drawn per episode from
``--fault-seed`` (:mod:`cable_mj.envs.perturbations`; its draw is each row's ``fault``, its recovery
time ``recovery_s``), ``--disable-at`` turns ``--disable-robot`` into a failure at that time."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from cable_mj import methods
from cable_mj.commands.options import BACKEND_NAMES, add_set_option, add_task_option, check_threads, params_from_args
from cable_mj.envs.perturbations import FAULT_SEED, PERTURBATIONS
from cable_mj.envs.target_sets import load_targets
from cable_mj.envs.tasks import episode_draw, get_task, standard_targets
from cable_mj.errors import CableMJError
from cable_mj.io.outputs import OutputFile, claim
from cable_mj.methods import controller_for, load_policy
from cable_mj.methods.training import params_record


def register(sub) -> None:
    p = sub.add_parser(
        "evaluate", help="run a controller closed-loop on the test targets and report success, arrival, cost and effort"
    )
    p.add_argument(
        "--method", choices=methods.names(), help="the method every robot runs, one of `cable-mj methods` (or --team)"
    )
    p.add_argument(
        "--team",
        metavar="M1,M2,...",
        help="a mixed team: robot i runs method Mi's controller (METHOD or "
        "METHOD:FILE per robot, e.g. gfs,gfs,gfs,ppo,ppo)",
    )
    p.add_argument("--robots", type=int, required=True, metavar="N", help="team size (>= 3)")
    add_task_option(p, "the task whose test episodes to run")
    p.add_argument(
        "--controller",
        type=Path,
        help="controller file (default: the shipped one for the method, N and "
        "task; else trained on reach-random, else on reach)",
    )
    p.add_argument(
        "--targets",
        type=Path,
        help="JSON list of [x, y] (default: the task's 100 test targets for N; "
        "the task's physics are still drawn per episode)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        metavar="K",
        help="only the first K test episodes (default: all 100): their targets and physics; sensor "
        "noise is drawn for the batch run, so a noisy task's K episodes meet other noise",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="S",
        help="draw the episodes' physics, delays and sensor noise from this seed (default: the "
        "task's standard test draws, the same for every method)",
    )
    p.add_argument("--backend", choices=BACKEND_NAMES, default="mujoco", help="physics (default: mujoco)")
    p.add_argument(
        "--disable-robot",
        type=int,
        nargs="+",
        action="extend",
        default=[],
        metavar="I",
        help="hold these robots' motors at 0 V all episode (from --disable-at)",
    )
    p.add_argument(
        "--disable-at",
        type=float,
        default=0.0,
        metavar="S",
        help="the disabled robots fail at this time, s (default 0: all episode)",
    )
    p.add_argument(
        "--fault",
        choices=tuple(PERTURBATIONS),
        help="a mid-episode perturbation, drawn per episode (which robot, when, how much): "
        + "; ".join(f"{k}: {v.summary}" for k, v in PERTURBATIONS.items()),
    )
    p.add_argument(
        "--fault-seed",
        type=int,
        default=FAULT_SEED,
        metavar="S",
        help=f"seed of the --fault draws (default {FAULT_SEED}, the scorecard's)",
    )
    p.add_argument("--threads", type=int, default=None, help="worker threads (default: every core)")
    p.add_argument("--json", type=Path, metavar="OUT.json", help="write the summary and per-episode rows here")
    add_set_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    out = OutputFile(args.json, "--json output") if args.json is not None else None
    if (args.method is None) == (args.team is None):
        raise CableMJError("give --method or --team (one of the two)")
    if args.team is not None and args.controller is not None:
        raise CableMJError("--controller is for --method; give a team member's file as METHOD:FILE in --team")
    if args.fault_seed < 0:
        raise CableMJError(f"--fault-seed must be >= 0, got {args.fault_seed}")
    if args.seed is not None and args.seed < 0:
        raise CableMJError(f"--seed must be >= 0, got {args.seed}")
    if args.episodes is not None and not 1 <= args.episodes <= 100_000:
        raise CableMJError(f"--episodes must lie in 1..100000, got {args.episodes}")
    from cable_mj.envs.perturbations import draw_faults, failing_from
    from cable_mj.envs.rollout import (  # numba: after the path checks
        dead_mask,
        episode_rows,
        run_episodes,
        summarize,
        summarize_recovery,
    )
    from cable_mj.methods.team import parse_team, team_policy
    from cable_mj.reports.tracking import summarize_tracking

    threads = check_threads(args.threads)
    params = params_from_args(args.robots, args.set, args.task)
    task = get_task(args.task)
    members = parse_team(args.team, params.n_robots) if args.team else None
    if args.targets and task.paths:
        raise CableMJError(f"task {task.name!r} has moving targets (its own paths): --targets does not apply")
    targets = load_targets(args.targets, params) if args.targets else standard_targets(task, params, "test")
    faults = draw_faults(args.fault, params, len(targets), args.fault_seed) if args.fault else None
    draw = episode_draw(task, params, len(targets), "test", args.seed).head(args.episodes)
    targets = targets[: args.episodes]  # the first K of the episodes the full run meets
    if draw.paths is not None:
        targets = draw.paths[:, 0]  # where each moving target starts (the rows' ``target``)
    faults = failing_from(
        dead_mask(params.n_robots, args.disable_robot, len(targets)),
        args.disable_at,
        params,
        None if faults is None else faults.take(slice(len(targets))),
    )
    controller, trained_on = args.controller, None
    if members is not None:
        policy = team_policy(members, params, args.task)
    else:
        if controller is None and methods.get(args.method).takes_file:
            controller, trained_on = controller_for(args.method, params.n_robots, args.task)
            print(
                f"controller: {controller.name}"
                + ("" if trained_on == args.task else f" (trained on {trained_on}: none shipped for {args.task})"),
                file=sys.stderr,
            )
        policy = load_policy(args.method, params, controller, task=args.task)
    with claim(out):
        start = time.perf_counter()
        episodes = run_episodes(
            params,
            policy,
            None if draw.paths is not None else targets,
            backend=args.backend,
            faults=faults,
            progress=True,
            threads=threads,
            **draw.episode_kwargs(),
        )
        rows = [
            {**row, "draw": values, "fault": fault}
            for row, values, fault in zip(
                episode_rows(episodes, targets),
                draw.rows() or [{}] * len(targets),
                faults.records(params.control_period),
            )
        ]
        tracking = None
        if draw.paths is not None:
            tracking = summarize_tracking(episodes, draw, task.name)
            for b, row in enumerate(rows):
                row.update(
                    rms_error_m=float(episodes.rms_error[b]),
                    max_error_m=float(episodes.max_error[b]),
                    inside_fraction=float(episodes.inside_fraction[b]),
                )
        report = {
            "method": args.method or "team",
            "team": args.team,
            "n_robots": params.n_robots,
            "task": args.task,
            "backend": args.backend,
            "observations": getattr(policy, "observations", "paper"),
            "controller": str(controller) if controller else None,
            "trained_on": trained_on,
            "targets": str(args.targets) if args.targets else "test",
            "seed": args.seed,
            "noise_seed": draw.seed,
            "params": params_record(params),
            "disabled_robots": sorted(set(args.disable_robot)),
            "disabled_at_s": args.disable_at,
            "fault": args.fault,
            "fault_seed": args.fault_seed if args.fault else None,
            **summarize(episodes),
            **summarize_recovery(episodes),
            "tracking": tracking,
            "wall_s": time.perf_counter() - start,
            "episodes": rows,
        }
        print(summary_line(report))  # first: a result that cannot be written is still shown
        if out is not None:
            out.write_text(json.dumps(report, indent=1) + "\n")
    return 0


def summary_line(report: dict) -> str:
    """One human line: counts, arrival times, cost and steady-state error."""

    def fmt(x, unit="", scale=1.0, digits=2):
        return "-" if x is None else f"{x * scale:.{digits}f}{unit}"

    return (
        f"{report['method']} N={report['n_robots']} {report['task']} ({report['backend']}): "
        f"{report['successes']}/{report['n']} succeed, {report['arrivals']}/{report['n']} arrive, "
        f"arrival mean/max {fmt(report['mean_arrival_s'])}/{fmt(report['max_arrival_s'], ' s')}, "
        f"cost {fmt(report['mean_cost'], digits=3)}, "
        f"SSE mean/max {fmt(report['mean_sse_m'], scale=100)}/{fmt(report['max_sse_m'], ' cm', 100)}, "
        f"{report['broken']} broken, |dV| {fmt(report['mean_abs_dv_v'], ' V')}, {report['wall_s']:.1f} s"
        + tracking_line(report.get("tracking"))
        + recovery_line(report)
    )


def recovery_line(report: dict) -> str:
    """The recovery figures, when a perturbation struck."""
    if report.get("recovered") is None:
        return ""
    return (
        f"; after the fault: {report['recovered']}/{report['faulted']} back within 2 cm for good, recovery mean/max "
        f"{'-' if report['mean_recovery_s'] is None else format(report['mean_recovery_s'], '.2f')}/"
        f"{'-' if report['max_recovery_s'] is None else format(report['max_recovery_s'], '.2f')} s"
    )


def tracking_line(tracking: dict | None) -> str:
    """The moving-target figures, when the task has them."""
    if tracking is None:
        return ""
    return (
        f"; tracking: RMS error {100 * tracking['mean_rms_error_m']:.2f} cm, max {100 * tracking['mean_max_error_m']:.2f}"
        f" cm, {100 * tracking['mean_inside_fraction']:.0f} % of the time within 2 cm"
    )
