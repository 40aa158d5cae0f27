"""Where the package's data lives, installed or not: found through ``importlib.resources``.

``models/`` and ``controllers/`` sit at the repository root and are mapped into the package as
``cable_mj.models`` and ``cable_mj.controllers`` (``pyproject.toml``, ``package-dir``), so the
same lookup finds the checkout's directories in an editable install and the wheel's copies in
site-packages.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def data_dir(package: str) -> Path:
    """The directory of a data package as a filesystem path (installs are never zipped)."""
    return Path(str(files(package)))


def models_dir() -> Path:
    return data_dir("cable_mj.models")


def controllers_dir() -> Path:
    return data_dir("cable_mj.controllers")
