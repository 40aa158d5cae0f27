"""Controller files: one JSON schema for every learned method.

``{"schema": "cable_mj.controller", "schema_version": 1, "kind": ..., "n_robots": N | null,
"metadata": {...}, "controller": {...}}``. ``n_robots`` is null for a controller that serves any
team (the shared GFS). Loading checks the schema, the kind and the team size and names the
problem in one line; writing is atomic, so an interrupted save never corrupts a shipped file.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from cable_mj.atomic import write_text_atomic
from cable_mj.errors import CableMJError
from cable_mj.package_data import controllers_dir

SCHEMA = "cable_mj.controller"
SCHEMA_VERSION = 1
#: Where the shipped controllers live: the package data ``cable_mj.controllers`` (the repository's
#: controllers/ directory in a checkout).
SHIPPED_DIR = controllers_dir()


def save_controller(path: str | Path, kind: str, n_robots: int | None, controller: dict, metadata: dict) -> Path:
    doc = {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "kind": kind, "n_robots": n_robots,
           "metadata": metadata, "controller": controller}
    path = Path(path)
    write_text_atomic(path, json.dumps(doc, indent=1) + "\n")
    return path


def read_controller(path: str | Path) -> dict:
    """The parsed document of any controller file, after checking its schema."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise CableMJError(f"controller file not found: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CableMJError(f"controller file {path} is corrupt (not valid JSON: {err})") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise CableMJError(f"{path} is not a cable_mj controller file (missing schema {SCHEMA!r})")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise CableMJError(f"{path} has schema version {doc.get('schema_version')!r}; this cable_mj reads {SCHEMA_VERSION}")
    return doc


def load_controller(path: str | Path, kind: str, n_robots: int | None = None) -> dict:
    """The parsed document, after checking it is a ``kind`` controller usable by ``n_robots`` robots."""
    doc = read_controller(path)
    if doc.get("kind") != kind:
        raise CableMJError(f"{path} holds a {doc.get('kind')!r} controller, not {kind!r}")
    file_n = doc.get("n_robots")
    if n_robots is not None and file_n is not None and file_n != n_robots:
        raise CableMJError(f"{path} was trained for {file_n} robots, not {n_robots}")
    if not isinstance(doc.get("controller"), dict):
        raise CableMJError(f"{path} has no 'controller' section")
    return doc


def shipped_path(name: str) -> Path:
    return SHIPPED_DIR / name


def git_commit() -> str:
    """The commit the code runs at (recorded in controller metadata), or 'unknown'."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
