"""``cable-mj study``: the paper's comparison and the studies past it, from the shipped controllers."""

from __future__ import annotations

import time
from pathlib import Path

from cable_mj.outputs import OutputDir, show
from cable_mj.study import QUICK, StudyConfig, run_study


def register(sub) -> None:
    p = sub.add_parser("study", help="score GFS and Q-learning on the test targets; write study.md, plots, videos")
    p.add_argument("--out", type=Path, default=Path("renders"), help="output directory (default renders/)")
    p.add_argument("--quick", action="store_true", help="a reduced study (8 targets, twin backend, no videos)")
    p.add_argument("--no-figures", action="store_true", help="tables only: skip plots and videos")
    p.set_defaults(func=run)


def run(args) -> int:
    out = OutputDir(args.out, "--out directory", marker="study.json")
    start = time.perf_counter()
    config = QUICK if args.quick else StudyConfig()
    results = run_study(out, config, figures=not args.no_figures)
    best = ", ".join(f"{r['method']} N={r['n_robots']}: {r['successes']}/{r['n']}" for r in results["comparison"])
    print(f"wrote {show(out.path / 'study.md')} in {time.perf_counter() - start:.0f} s; success {best}")
    return 0
