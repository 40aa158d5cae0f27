"""``cable-mj sweep`` (every method x N x task x seed trained and scored as a Ray task, on an
embedded local cluster or, with ``--address``, an existing one; resumable) and
``cable-mj sweep-report`` (statistics over seeds: IQM with bootstrap intervals, probability of
improvement, performance profiles; the learning curves; tidy per-episode, per-seed and per-curve-point
tables)."""

from __future__ import annotations

from pathlib import Path

from cable_mj.reports import sweep, sweep_report


def register(sub) -> None:
    p = sub.add_parser("sweep", help="train and score every (method, N, task, seed) as Ray tasks (resumable)")
    p.add_argument(
        "--methods",
        nargs="+",
        default=["gfs", "qlearn", "ppo"],
        help=f"some of {', '.join(sweep.sweep_methods())} (default: gfs qlearn ppo)",
    )
    p.add_argument("--robots", type=int, nargs="+", default=[3, 5], help="team sizes (default: 3 5)")
    p.add_argument("--tasks", nargs="+", default=["reach"], help="tasks of cable_mj.envs.tasks (default: reach)")
    p.add_argument("--seeds", type=int, default=5, help="training seeds 0..K-1 per cell (default: 5)")
    p.add_argument(
        "--budget",
        choices=sweep.BUDGETS,
        default="default",
        help="default: each trainer's defaults for the team; laptop: GA 20 generations, PPO 2M env-steps; "
        "tiny: seconds per run (tests); shipped: the recipe the shipped file of each cell was trained with",
    )
    p.add_argument("--address", default=None, help="join this Ray cluster (default: start an embedded local one)")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the embedded cluster (default: all)")
    p.add_argument("--out", required=True, help="sweep folder: one folder per run, finished runs skipped")
    p.set_defaults(func=run)
    r = sub.add_parser(
        "sweep-report",
        help="statistics over seeds (IQM, bootstrap intervals, probability of "
        "improvement), learning curves and tidy CSV tables of a sweep",
    )
    r.add_argument("folder", type=Path, help="a sweep's --out folder")
    r.add_argument(
        "--out",
        type=Path,
        default=None,
        help="write sweep.md, sweep.json, the figures and the CSV tables here (default: FOLDER)",
    )
    r.add_argument("--no-shipped", action="store_true", help="do not score the shipped controllers beside the seeds")
    r.set_defaults(func=run_report)


def run(args) -> int:
    runs = sweep.specs(args.methods, args.robots, args.tasks, args.seeds)
    sweep.run_sweep(runs, args.out, args.budget, address=args.address, num_cpus=args.num_cpus)
    print(sweep_report.report(args.out)["text"])
    return 0


def run_report(args) -> int:
    print(sweep_report.report(args.folder, args.out, shipped=not args.no_shipped)["text"])
    return 0
