"""How long each command takes to refuse an output path it cannot write (a fresh process each
time, so every import counts): the checks come before the heavy imports, so this is the cost of
starting Python and ``import cable_mj``. Prints one line per command, the fastest of ``--repeat``
runs (the one least slowed by other jobs), then the load average.

    PYTHONPATH=src python benchmarks/bench_bad_paths.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

BAD = "/dev/full/x.json"  # under a device: refused by the output layer's checks
COMMANDS = {
    "train ppo": ["train", "ppo", "--out", BAD],
    "train gfs": ["train", "gfs", "--out", BAD],
    "train qlearn": ["train", "qlearn", "--out", BAD],
    "evaluate": ["evaluate", "--method", "gfs", "--robots", "3", "--json", BAD],
    "sweep": ["sweep", "--methods", "gfs", "--robots", "3", "--out", "/dev/full"],
    "sweep-report": ["sweep-report", "/dev/full"],
    "show": ["show", "gfs3", "--out", "/dev/full/x.png"],
    "render": ["render", "--target", "0", "0", "--out", "/dev/full/x.mp4"],
}


def refuse_s(argv: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "cable_mj.cli", *argv], capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if done.returncode != 2:
        raise SystemExit(f"cable-mj {' '.join(argv)}: exit {done.returncode}, expected 2: {done.stderr[-300:]}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    for name, argv in COMMANDS.items():
        print(f"{name:13} {min(refuse_s(argv) for _ in range(args.repeat)):.2f} s")
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
