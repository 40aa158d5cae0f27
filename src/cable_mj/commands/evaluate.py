"""``cable-mj evaluate``: score a method's controller on a task's test episodes (the test protocol of docs/protocol.md).

``--task T`` runs the task's standard test episodes (:func:`cable_mj.tasks.standard_episodes`:
its targets and its seeded per-episode draws of physics, delay and noise, the same every
method meets) with the shipped controller for the method, team and task
(:func:`cable_mj.methods.controller_for`: trained on T, else on reach-random, else on reach;
the file used is printed and recorded); ``--controller`` overrides it. Each episode's drawn
values are in its ``--json`` row (``draw``)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from cable_mj.commands.options import (BACKEND_NAMES, add_set_option, add_task_option, check_threads,
                                       params_from_args)
from cable_mj.methods import LEARNED, METHODS, controller_for, load_policy
from cable_mj.outputs import OutputFile, claim
from cable_mj.scenarios import load_targets
from cable_mj.tasks import get_task, standard_episodes, standard_rng
from cable_mj.training import params_record


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="run a controller closed-loop on the test targets and report success, arrival, cost and effort")
    p.add_argument("--method", choices=METHODS, required=True)
    p.add_argument("--robots", type=int, required=True, metavar="N", help="team size (>= 3)")
    add_task_option(p, "the task whose test episodes to run")
    p.add_argument("--controller", type=Path, help="controller file (default: the shipped one for the method, N and "
                                                   "task; else trained on reach-random, else on reach)")
    p.add_argument("--targets", type=Path, help="JSON list of [x, y] (default: the task's 100 test targets for N; "
                                                "the task's physics are still drawn per episode)")
    p.add_argument("--backend", choices=BACKEND_NAMES, default="mujoco", help="physics (default: mujoco)")
    p.add_argument("--disable-robot", type=int, nargs="+", action="extend", default=[], metavar="I",
                   help="hold these robots' motors at 0 V all episode")
    p.add_argument("--threads", type=int, default=None, help="worker threads (default: every core)")
    p.add_argument("--json", type=Path, metavar="OUT.json", help="write the summary and per-episode rows here")
    add_set_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    out = OutputFile(args.json, "--json output") if args.json is not None else None
    from cable_mj.rollout import dead_mask, episode_rows, run_episodes, summarize  # numba: after the path checks

    threads = check_threads(args.threads)
    params = params_from_args(args.robots, args.set, args.task)
    task = get_task(args.task)
    if args.targets:
        targets = load_targets(args.targets, params)
        draw = task.draw(params, len(targets), standard_rng(task, params.n_robots, "test"))
    else:
        targets, draw = standard_episodes(task, params, "test")
    dead = dead_mask(params.n_robots, args.disable_robot, len(targets))
    controller, trained_on = args.controller, None
    if controller is None and args.method in LEARNED:
        controller, trained_on = controller_for(args.method, params.n_robots, args.task)
        print(f"controller: {controller.name}" + ("" if trained_on == args.task else
                                                  f" (trained on {trained_on}: none shipped for {args.task})"),
              file=sys.stderr)
    policy = load_policy(args.method, params, controller)
    with claim(out):
        start = time.perf_counter()
        episodes = run_episodes(params, policy, targets, backend=args.backend, dead=dead, progress=True,
                                threads=threads, **draw.episode_kwargs())
        rows = [{**row, "draw": values} for row, values in
                zip(episode_rows(episodes, targets), draw.rows() or [{}] * len(targets))]
        report = {"method": args.method, "n_robots": params.n_robots, "task": args.task, "backend": args.backend,
                  "controller": str(controller) if controller else None, "trained_on": trained_on,
                  "targets": str(args.targets) if args.targets else "test", "params": params_record(params),
                  "disabled_robots": sorted(set(args.disable_robot)), **summarize(episodes),
                  "wall_s": time.perf_counter() - start, "episodes": rows}
        print(summary_line(report))  # first: a result that cannot be written is still shown
        if out is not None:
            out.write_text(json.dumps(report, indent=1) + "\n")
    return 0


def summary_line(report: dict) -> str:
    """One human line: counts, arrival times, cost and steady-state error."""
    def fmt(x, unit="", scale=1.0, digits=2):
        return "-" if x is None else f"{x * scale:.{digits}f}{unit}"

    return (f"{report['method']} N={report['n_robots']} {report['task']} ({report['backend']}): "
            f"{report['successes']}/{report['n']} succeed, {report['arrivals']}/{report['n']} arrive, "
            f"arrival mean/max {fmt(report['mean_arrival_s'])}/{fmt(report['max_arrival_s'], ' s')}, "
            f"cost {fmt(report['mean_cost'], digits=3)}, "
            f"SSE mean/max {fmt(report['mean_sse_m'], scale=100)}/{fmt(report['max_sse_m'], ' cm', 100)}, "
            f"{report['broken']} broken, |dV| {fmt(report['mean_abs_dv_v'], ' V')}, {report['wall_s']:.1f} s")
