"""``cable-mj evaluate``: score a method's controller on a target set (SPEC §5 test protocol)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from cable_mj.commands.options import add_set_option, check_threads, params_from_args
from cable_mj.methods import METHODS, load_policy
from cable_mj.backends import BACKENDS
from cable_mj.outputs import OutputFile, claim
from cable_mj.rollout import dead_mask, episode_rows, run_episodes, summarize
from cable_mj.scenarios import load_targets, scenario_set
from cable_mj.training import params_record


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="run a controller closed-loop on the test targets and report SPEC §5 figures")
    p.add_argument("--method", choices=METHODS, required=True)
    p.add_argument("--robots", type=int, required=True, metavar="N", help="team size (>= 3)")
    p.add_argument("--controller", type=Path, help="controller file (default: the shipped one)")
    p.add_argument("--targets", type=Path, help="JSON list of [x, y] (default: the 100 test targets for N)")
    p.add_argument("--backend", choices=tuple(BACKENDS), default="mujoco", help="physics (default: mujoco)")
    p.add_argument("--disable-robot", type=int, nargs="+", action="extend", default=[], metavar="I",
                   help="hold these robots' motors at 0 V all episode")
    p.add_argument("--threads", type=int, default=None, help="worker threads (default: every core)")
    p.add_argument("--json", type=Path, metavar="OUT.json", help="write the summary and per-episode rows here")
    add_set_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    out = OutputFile(args.json, "--json output") if args.json is not None else None
    threads = check_threads(args.threads)
    params = params_from_args(args.robots, args.set)
    targets = load_targets(args.targets, params) if args.targets else scenario_set(params, "test")
    dead = dead_mask(params.n_robots, args.disable_robot, len(targets))
    policy = load_policy(args.method, params, args.controller)
    with claim(out):
        start = time.perf_counter()
        episodes = run_episodes(params, policy, targets, backend=args.backend, dead=dead, progress=True,
                                threads=threads)
        report = {"method": args.method, "n_robots": params.n_robots, "backend": args.backend,
                  "controller": str(args.controller) if args.controller else None,
                  "targets": str(args.targets) if args.targets else "test", "params": params_record(params),
                  "disabled_robots": sorted(set(args.disable_robot)), **summarize(episodes),
                  "wall_s": time.perf_counter() - start, "episodes": episode_rows(episodes, targets)}
        print(summary_line(report))  # first: a result that cannot be written is still shown
        if out is not None:
            out.write_text(json.dumps(report, indent=1) + "\n")
    return 0


def summary_line(report: dict) -> str:
    """One human line: counts, arrival times, cost and steady-state error."""
    def fmt(x, unit="", scale=1.0, digits=2):
        return "-" if x is None else f"{x * scale:.{digits}f}{unit}"

    return (f"{report['method']} N={report['n_robots']} ({report['backend']}): "
            f"{report['successes']}/{report['n']} succeed, {report['arrivals']}/{report['n']} arrive, "
            f"arrival mean/max {fmt(report['mean_arrival_s'])}/{fmt(report['max_arrival_s'], ' s')}, "
            f"cost {fmt(report['mean_cost'], digits=3)}, "
            f"SSE mean/max {fmt(report['mean_sse_m'], scale=100)}/{fmt(report['max_sse_m'], ' cm', 100)}, "
            f"{report['broken']} broken, {report['wall_s']:.1f} s")
