"""Controller files: one JSON schema for every learned method.

``{"schema": "cable_mj.controller", "schema_version": 2, "kind": ..., "n_robots": N | null,
"metadata": {...}, "controller": {"frame": ..., "systems": [...], ...}}``. ``systems`` holds one
controller per robot, or one for every robot (the shared GFS, whose ``n_robots`` is null: it
serves any team). Everything a controller needs is in this one file, so it is written in one
atomic step and a reader never sees parts of two runs. Version 1 files (``systems`` was called
``robots``; a Q-learning file kept its greedy tables in a ``.table.npz`` beside it) still load.

Loading checks the schema, the kind and the team size and names the problem in one line.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from cable_mj.errors import CableMJError
from cable_mj.io.outputs import as_output, show
from cable_mj.io.package_data import controllers_dir
from cable_mj.io.readers import read_json

SCHEMA = "cable_mj.controller"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
#: Where the shipped controllers live: the package data ``cable_mj.controllers`` (the repository's
#: controllers/ directory in a checkout).
SHIPPED_DIR = controllers_dir()


def save_controller(out, kind: str, n_robots: int | None, controller: dict, metadata: dict) -> Path:
    """Write a controller file (``out``: a path or a claimed :class:`~cable_mj.io.outputs.OutputFile`)."""
    doc = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "kind": kind,
        "n_robots": n_robots,
        "metadata": metadata,
        "controller": controller,
    }
    return as_output(out, "controller file").write_text(json.dumps(doc, indent=1) + "\n")


def read_controller(path: str | Path) -> dict:
    """The parsed document of any controller file, after checking its schema; a version 1
    document is returned in version 2's shape (``controller["systems"]``)."""
    path = Path(path)
    doc = read_json(path, "controller file")
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise CableMJError(f"{show(path)} is not a cable_mj controller file (missing schema {SCHEMA!r})")
    version = doc.get("schema_version")
    if version not in READABLE_VERSIONS or isinstance(version, bool):
        raise CableMJError(f"{show(path)} has schema version {version!r}; this cable_mj reads {READABLE_VERSIONS}")
    controller = doc.get("controller")
    if not isinstance(controller, dict):
        raise CableMJError(f"{show(path)} has no 'controller' section")
    if version == 1 and "robots" in controller:
        controller["systems"] = controller.pop("robots")
    if not isinstance(doc.get("metadata", {}), dict):
        raise CableMJError(f"{show(path)}: 'metadata' must be an object")
    n = doc.get("n_robots")
    if n is not None and (not isinstance(n, int) or isinstance(n, bool) or n < 3):
        raise CableMJError(f"{show(path)}: n_robots must be null or an integer >= 3, got {n!r}")
    return doc


def load_controller(path: str | Path, kind: str, n_robots: int | None = None) -> dict:
    """The parsed document, after checking it is a ``kind`` controller usable by ``n_robots`` robots."""
    doc = read_controller(path)
    if doc.get("kind") != kind:
        raise CableMJError(f"{show(path)} holds a {doc.get('kind')!r} controller, not {kind!r}")
    file_n = doc.get("n_robots")
    if n_robots is not None and file_n is not None and file_n != n_robots:
        raise CableMJError(f"{show(path)} was trained for {file_n} robots, not {n_robots}")
    return doc


def systems(path, doc: dict, count: int) -> list:
    """The file's per-robot (or shared) systems: a list of ``count`` entries."""
    found = doc["controller"].get("systems")
    if not isinstance(found, list) or len(found) != count:
        have = len(found) if isinstance(found, list) else "no"
        raise CableMJError(f"{show(path)} must hold {count} system(s) under 'systems', has {have}")
    return found


def shipped_path(name: str) -> Path:
    return SHIPPED_DIR / name


def task_file_name(stem: str, task: str = "reach") -> str:
    """The file name of a controller trained on ``task``: ``gfs5.json`` for the paper's
    ``reach``, ``gfs5-reach-heavy.json``, ``gfs-shared-reach-random.json``, ... otherwise."""
    return f"{stem}.json" if task == "reach" else f"{stem}-{task}.json"


#: What :func:`git_commit` records, so a reader checks a recorded commit by the writer's own rule.
COMMIT_PATTERN = r"[0-9a-f]{4,40}(\+dirty)?|unknown"


def git_commit() -> str:
    """The commit the code runs at (recorded in controller metadata), ``+dirty`` after it when
    tracked files differ from it (the code that ran is then not that commit's), or 'unknown'."""
    here = Path(__file__).parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
        commit = out.stdout.strip()
        if not commit:
            return "unknown"
        dirty = subprocess.run(["git", "diff", "--quiet", "HEAD", "--"], cwd=here, capture_output=True, timeout=5)
        return commit + ("+dirty" if dirty.returncode == 1 else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
