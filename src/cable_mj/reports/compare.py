"""Which numbers of a study moved against an earlier one (``cable-mj study --compare OLD/study.json``),
so a user sees at once whether their machine reproduces the committed study and the README.

Every number under ``results`` is a cell, named by its path with each row labelled by what
identifies it (method, team, task, ...). A count (an int) that changed is listed first: it is
a different outcome. A float moved when its relative change exceeds :data:`RELATIVE` (the
physics' own agreement with MuJoCo); controllers that chatter move their effort and cost
figures in the last digits on another numpy or CPU (tests/test_shipped_scores.py measures by
how much), their counts stay."""

from __future__ import annotations

import math

from cable_mj.errors import CableMJError
from cable_mj.io.readers import read_json

RELATIVE = 1e-9
#: Fields that say which row a dict is, in the order they make its label.
IDENTITY = ("method", "n_robots", "level", "task", "backend", "parameter", "factor", "sigma", "layout", "kind")
#: Timings are the machine's, not results.
IGNORED = ("wall_s",)


def load_results(path, what: str = "--compare study") -> dict:
    """The ``results`` of a study.json, or a one-line error."""
    data = read_json(path, what)
    if not isinstance(data, dict) or not isinstance(data.get("results"), dict):
        raise CableMJError(f"{what} {path} is not a study.json (no 'results' object)")
    return data["results"]


def _labels(rows: list) -> list[str]:
    """A label per list entry: a row by what identifies it (so a row added to a table does not
    shift every row after it), ``#k`` for the k-th repeat of a label; anything else by index."""
    out: list[str] = []
    seen: dict[str, int] = {}
    for i, row in enumerate(rows):
        parts = [
            f"{k}={row[k]}"
            for k in IDENTITY
            if isinstance(row, dict) and k in row and not isinstance(row[k], (dict, list))
        ]
        if not parts:
            out.append(f"[{i}]")
            continue
        label = ", ".join(parts)
        seen[label] = seen.get(label, 0) + 1
        out.append(f"[{label}" + (f" #{seen[label]}" if seen[label] > 1 else "") + "]")
    return out


def cells(tree, path: str = "") -> dict[str, object]:
    """Every number (and every string, to spot rows that changed identity) under ``tree`` by path."""
    out: dict[str, object] = {}
    if isinstance(tree, dict):
        for key, value in tree.items():
            if key not in IGNORED:
                out.update(cells(value, f"{path}.{key}" if path else str(key)))
    elif isinstance(tree, list):
        for label, value in zip(_labels(tree), tree):
            out.update(cells(value, path + label))
    elif isinstance(tree, (bool, int, float, str)) or tree is None:
        out[path] = tree
    return out


def _relative(old: float, new: float) -> float:
    if math.isnan(old) and math.isnan(new):
        return 0.0
    return abs(new - old) / max(abs(old), abs(new), 1e-300)


def compare(old: dict, new: dict) -> dict:
    """The cells of ``new`` that differ from ``old``: changed counts and other values, floats
    moved by more than :data:`RELATIVE` (largest first), and cells only one side has."""
    a, b = cells(old), cells(new)
    counts: list[dict] = []
    floats: list[dict] = []
    other: list[dict] = []
    for path in sorted(a.keys() & b.keys()):
        x, y = a[path], b[path]
        if (
            isinstance(x, bool)
            or isinstance(y, bool)
            or not isinstance(x, (int, float))
            or not isinstance(y, (int, float))
        ):
            if x != y:
                other.append({"cell": path, "old": x, "new": y})
        elif isinstance(x, int) and isinstance(y, int):
            if x != y:
                counts.append({"cell": path, "old": x, "new": y, "change": y - x})
        elif _relative(float(x), float(y)) > RELATIVE:
            floats.append({"cell": path, "old": x, "new": y, "change": y - x, "relative": _relative(x, y)})
    floats.sort(key=lambda r: -r["relative"])
    return {
        "cells": len(a.keys() & b.keys()),
        "counts": counts,
        "floats": floats,
        "other": other,
        "only_old": sorted(a.keys() - b.keys()),
        "only_new": sorted(b.keys() - a.keys()),
    }


def report(diff: dict, most: int = 60) -> str:
    """A plain-text summary: one line of totals, then the moved cells (counts first)."""
    moved = len(diff["counts"]) + len(diff["floats"]) + len(diff["other"])
    lines = [
        f"compared {diff['cells']} cells: {moved} moved ({len(diff['counts'])} counts, {len(diff['floats'])} "
        f"floats beyond {RELATIVE:g} relative, {len(diff['other'])} other); {len(diff['only_old'])} only in the "
        f"old study, {len(diff['only_new'])} only in the new"
    ]
    rows = [f"  count {r['cell']}: {r['old']} -> {r['new']} ({r['change']:+d})" for r in diff["counts"]]
    rows += [f"  {r['cell']}: {r['old']!r} -> {r['new']!r}" for r in diff["other"]]
    rows += [f"  {r['cell']}: {r['old']:.6g} -> {r['new']:.6g} ({100 * r['relative']:.2g} %)" for r in diff["floats"]]
    lines += rows[:most]
    if len(rows) > most:
        lines.append(f"  ... and {len(rows) - most} more")
    return "\n".join(lines)
