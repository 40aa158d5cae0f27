"""cable_mj is a real package: its data is found through importlib.resources, and a wheel built
from this checkout installs into a fresh environment and runs from any directory."""

import os
import site
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from cable_mj.io.controller_files import shipped_path
from cable_mj.io.package_data import models_dir

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_pyproject_lists_every_package():
    """setuptools is given an explicit package list (the data packages need package-dir), so a
    new subpackage must be added there or the wheel would leave it out."""
    found = {".".join(p.parent.relative_to(ROOT / "src").parts) for p in (ROOT / "src").rglob("__init__.py")}
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    assert listed == found | {"cable_mj.models", "cable_mj.controllers"}


def test_package_data_is_found():
    assert (models_dir() / "cable5.xml").is_file()
    assert shipped_path("gfs5.json").is_file() and shipped_path("qlearn5.table.npz").is_file()


def test_license_is_declared():
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert PYPROJECT["project"]["license"] == "MIT"


def _run(args, cwd, env, timeout=600):
    result = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, (
        f"{' '.join(map(str, args))} failed:\n{result.stdout[-2000:]}\n{result.stderr[-3000:]}"
    )
    return result.stdout


@pytest.mark.slow
@pytest.mark.long
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    """Build the wheel, install it (no dependencies) into a fresh venv that borrows this
    environment's installed dependencies, and run the CLI from a directory outside the checkout."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    _run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", tmp_path / "dist", ROOT],
        cwd=tmp_path,
        env=env,
    )
    wheel = next((tmp_path / "dist").glob("cable_mj-*.whl"))
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=tmp_path, env=env)
    python = venv / "bin" / "python"
    _run(
        [sys.executable, "-m", "pip", "--python", python, "install", "--quiet", "--no-deps", wheel],
        cwd=tmp_path,
        env=env,
    )
    # The dependencies: this environment's site-packages, after the venv's own (which holds the wheel).
    # A .pth line only extends sys.path, so an editable cable_mj here is not picked up.
    own = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp_path, env).strip())
    (own / "borrowed-deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = _run(
        [
            python,
            "-c",
            "import cable_mj, cable_mj.io.package_data as d; print(cable_mj.__file__); "
            "print(d.models_dir()); print(d.controllers_dir())",
        ],
        work,
        env,
    )
    assert all(line.startswith(str(venv)) for line in where.split()), where
    cli = venv / "bin" / "cable-mj"
    out = _run([cli, "evaluate", "--method", "gfs", "--robots", "5", "--backend", "twin"], work, env)
    assert "100/100 succeed" in out, out
    # --no-figures: the quick study's figures replay four 20 s episodes in dm_control (about a
    # minute on 2 cores) and read no package data the tables do not; --workers 1: a second worker
    # would compile every kernel again into a cache of its own (tests/test_study.py runs two)
    out = _run([cli, "study", "--quick", "--no-figures", "--workers", "1", "--out", work / "study"], work, env)
    assert "gfs N=5: 8/8" in out and (work / "study" / "study.md").is_file(), out
