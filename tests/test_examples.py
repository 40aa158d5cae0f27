"""The examples run as a newcomer runs them: the quickstart script, and the notebook executed
cell by cell (nbclient), both headless."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_quickstart_script_writes_its_video_and_figure(tmp_path):
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "quickstart.py"), str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "100/100 succeed" in out.stdout
    assert (tmp_path / "quickstart.mp4").stat().st_size > 10_000 and (tmp_path / "quickstart.png").exists()


def test_notebook_executes_and_shows_a_frame_and_a_video(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    notebook = nbformat.read(EXAMPLES / "quickstart.ipynb", as_version=4)
    assert not any(cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code")  # committed clean
    nbclient.NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    html = [
        out.get("data", {}).get("text/html", "")
        for cell in notebook.cells
        if cell.cell_type == "code"
        for out in cell.outputs
    ]
    assert any("<img" in h for h in html) and any("<video" in h for h in html)
    assert "'successes': 100" in str(notebook.cells[-1].outputs)


def test_train_sb3_checks_its_arguments_before_importing_torch(tmp_path):
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "train_sb3.py"), "--timesteps", "0"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "--timesteps" in out.stderr and "Traceback" not in out.stderr
