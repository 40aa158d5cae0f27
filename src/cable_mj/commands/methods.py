"""``cable-mj methods``: every method of the registry (built in or from a plugin) with its kind,
whether and how it trains, and the controller files shipped for it, task by task."""

from __future__ import annotations

import re

from cable_mj import methods
from cable_mj.envs.tasks import TASKS
from cable_mj.io.controller_files import SHIPPED_DIR, task_file_name


def register(sub) -> None:
    p = sub.add_parser("methods", help="list every method: kind, training, shipped controllers per task")
    p.set_defaults(func=run)


def shipped(method: methods.Method) -> str:
    """The shipped files, by task: ``reach: N=3,5; reach-heavy: N=5`` (or ``any N``), ``-`` for
    none, empty for a method without files."""
    if method.stem is None:
        return ""
    per_task = []
    for task in TASKS:
        pattern = re.escape(task_file_name(method.stem, task)).replace(re.escape("{n}"), r"(\d+)")
        teams = sorted(
            int(m.group(1)) if method.per_team else 0
            for f in SHIPPED_DIR.glob("*.json")
            if (m := re.fullmatch(pattern, f.name))
        )
        if teams:
            per_task.append(f"{task}: " + ("N=" + ",".join(map(str, teams)) if method.per_team else "any N"))
    return "; ".join(per_task) or "-"


def run(args) -> int:
    rows = [("method", "kind", "trains", "shipped controllers", "what it is")]
    for m in methods.registry().values():
        trains = f"cable-mj train {m.training().name}" if m.trainer else "-"
        what = m.summary + (f" [plugin: {m.plugin}]" if m.plugin else "")
        rows.append((m.name, m.kind, trains, shipped(m), what))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r[:4], widths)) + "  " + r[4])
    return 0
