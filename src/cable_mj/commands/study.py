"""``cable-mj study``: the paper's comparison and the studies past it, from the shipped controllers."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from cable_mj.errors import CableMJError
from cable_mj.io.outputs import OutputDir, show
from cable_mj.reports import compare
from cable_mj.reports.study import QUICK, StudyConfig, run_study


def register(sub) -> None:
    p = sub.add_parser("study", help="score GFS and Q-learning on the test targets; write study.md, plots, videos")
    p.add_argument("--out", type=Path, default=Path("renders"), help="output directory (default renders/)")
    p.add_argument("--quick", action="store_true", help="a reduced study (8 targets, twin backend, no videos)")
    p.add_argument("--no-figures", action="store_true", help="tables only: skip plots and videos")
    p.add_argument(
        "--backend",
        choices=("twin", "mujoco"),
        default="twin",
        help="backend of the comparison (default twin; mujoco: every row in MuJoCo, about 4 more CPU-minutes); "
        "the paper's methods run in both either way",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="K",
        help="processes: with 2 (the default) two workers take the parts and the videos, each the next "
        "when it is free; 1 runs everything in this process",
    )
    p.add_argument(
        "--compare",
        type=Path,
        metavar="OLD/study.json",
        help="afterwards, list every number that moved against this earlier study (e.g. the committed "
        "renders/study.json, read before the new one replaces it)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    if args.workers not in (1, 2):
        raise CableMJError(f"--workers must be 1 or 2, got {args.workers}")
    out = OutputDir(args.out, "--out directory", marker="study.json")
    old = compare.load_results(args.compare) if args.compare else None
    start = time.perf_counter()
    config = dataclasses.replace(QUICK if args.quick else StudyConfig(), backend=args.backend)
    results = run_study(out, config, figures=not args.no_figures, workers=args.workers)
    best = ", ".join(f"{r['method']} N={r['n_robots']}: {r['successes']}/{r['n']}" for r in results["comparison"])
    print(f"wrote {show(out.path / 'study.md')} in {time.perf_counter() - start:.0f} s; success {best}")
    if old is not None:
        print(compare.report(compare.compare(old, results)))
    return 0
