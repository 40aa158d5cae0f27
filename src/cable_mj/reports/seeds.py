"""One recipe over its training seeds on the ladder: several controller files of one method (one
file per seed), each scored on every level and team on the test episodes, as the ladder scores the
shipped file. Per cell: each seed's strict successes, the interquartile mean of their success rates
with its stratified-bootstrap 95 % interval over seeds (:mod:`cable_mj.reports.intervals`), and how
many seeds hold it (at least :data:`HOLD` of the episodes), and each seed's mean arrival over the
centralised oracle's on the same episodes, with the IQM of those ratios; per file, whether it
holds every cell and its slowest cell's ratio. A seed is the statistical unit: a recipe that holds
the ladder with one seed in five is not a recipe that holds it.

    cable-mj seeds ppo-memory runs/s0.json runs/s1.json runs/s2.json runs/s3.json runs/s4.json
"""

from __future__ import annotations

import sys
from pathlib import Path

from tqdm import tqdm

from cable_mj.envs.tasks import get_task
from cable_mj.methods import load_policy
from cable_mj.reports import intervals, ladder

#: A cell is held by a seed that succeeds on at least this share of its test episodes.
HOLD = 0.95


def score(method: str, files: list[Path], levels, teams, backend: str = "twin", count: int | None = None) -> list[dict]:
    """Every file on every (team, level): the ladder's cell for each, in files x teams x levels
    order, each with its ``arrival_vs_oracle``; then the oracle's cells. Each file is loaded for
    each team first, so a wrong one is an error before any cell runs."""
    for f in files:
        for n in teams:
            load_policy(method, get_task(levels[0]).params(n_robots=n), f, task=levels[0])
    cells = [(f, n, lv) for f in files for n in teams for lv in levels] + [
        (None, n, lv) for n in teams for lv in levels
    ]
    rows = [
        {
            **ladder.measure(method if f else "oracle", lv, n, backend, count, controller=f),
            "file": str(f) if f else None,
        }
        for f, n, lv in tqdm(cells, file=sys.stderr, unit="cell", desc=f"{method} over {len(files)} seeds, oracle")
    ]
    return ladder.arrival_ratios(rows)


def _holds(row: dict) -> bool:
    return row["successes"] / row["n"] >= HOLD


def summary(rows: list[dict]) -> dict:
    """Per (team, level): each seed's successes and arrival over the oracle's, the IQMs over seeds
    with their intervals, the seeds holding it; per file: the cells it holds of all, its slowest
    ratio. The oracle's own rows only serve the ratios."""
    rows = [r for r in rows if r["file"] is not None]
    cells: dict[tuple[int, str], list[dict]] = {}
    for r in rows:
        cells.setdefault((r["n_robots"], r["level"]), []).append(r)
    per_cell = []
    for (n, level), runs in cells.items():
        ratios = [r["arrival_vs_oracle"] for r in runs]
        arrived = [x for x in ratios if x is not None]
        per_cell.append(
            {
                "n_robots": n,
                "level": level,
                "n": runs[0]["n"],
                "per_seed": [r["successes"] for r in runs],
                "iqm": intervals.iqm([r["successes"] / r["n"] for r in runs]),
                "held": sum(map(_holds, runs)),
                "seeds": len(runs),
                "arrival_vs_oracle": ratios,
                "arrival_iqm": intervals.iqm(arrived) if arrived else None,
            }
        )
    files = list(dict.fromkeys(r["file"] for r in rows))
    per_file = []
    for f in files:
        own = [r for r in rows if r["file"] == f]
        ratios = [r["arrival_vs_oracle"] for r in own if r["arrival_vs_oracle"] is not None]
        per_file.append(
            {
                "file": f,
                "held": sum(map(_holds, own)),
                "cells": len(own),
                "slowest_vs_oracle": max(ratios) if ratios else None,
            }
        )
    return {"cells": per_cell, "files": per_file}


def _ratio(x) -> str:
    return "—" if x is None else f"x{x:.2f}"


def markdown(method: str, result: dict) -> str:
    """A table per team size: levels down, each seed's successes (arrival x the oracle's), the IQMs
    [95 % intervals], seeds holding."""
    files = result["files"]
    lines = []
    for n in dict.fromkeys(c["n_robots"] for c in result["cells"]):
        lines += [
            f"{method}, N = {n}: strict successes of each seed's file on the test episodes (its mean arrival "
            f"over the oracle's), the IQMs over seeds [stratified-bootstrap 95 % intervals], seeds holding >= {HOLD:.0%}",
            "",
            "| level | "
            + " | ".join(f"seed file {k}" for k in range(len(files)))
            + " | successes IQM [95 % CI] | arrival x oracle IQM [95 % CI] | held |",
            "|---|" + "---|" * len(files) + "---|---|---|",
        ]
        for c in (c for c in result["cells"] if c["n_robots"] == n):
            iqm, arrival = c["iqm"], c["arrival_iqm"]
            seeds = " | ".join(f"{s}/{c['n']} ({_ratio(x)})" for s, x in zip(c["per_seed"], c["arrival_vs_oracle"]))
            pace = "—" if arrival is None else f"{arrival['iqm']:.2f} [{arrival['low']:.2f}, {arrival['high']:.2f}]"
            lines.append(
                f"| {c['level']} | {seeds} | {iqm['iqm']:.2f} [{iqm['low']:.2f}, {iqm['high']:.2f}] | {pace} "
                f"| {c['held']} of {c['seeds']} |"
            )
        lines.append("")
    every = sum(f["held"] == f["cells"] for f in files)
    lines += [f"Files holding every cell: {every} of {len(files)}.", ""]
    lines += [
        f"- seed file {k}: `{f['file']}`, {f['held']} of {f['cells']} cells held, its slowest cell "
        f"{_ratio(f['slowest_vs_oracle'])} the oracle's arrival"
        for k, f in enumerate(files)
    ]
    return "\n".join(lines) + "\n"
