"""A method from a user's own package: installed (here: its dist-info on the path), it registers
through the ``cable_mj.methods`` entry point and is then a method like a built-in one:
``cable-mj methods`` lists it, ``cable-mj evaluate --method`` scores it, the ladder and the
study have its row. Its minimum is an object with a name and ``policy(params, task)``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cable_mj import methods
from cable_mj.cli import main
from cable_mj.errors import CableMJError

PLUGIN = '''
"""A user's method: every robot reels in as far as the object is farther than the target."""
from cable_mj.envs.policy import DecentralisedPolicy


class FarReel:
    def __init__(self, params, gain):
        self.hold, self.gain, self.rho_scale, self.v_max = params.hold_voltage, gain, params.rho_scale, params.max_voltage

    def act(self, inputs):
        return (self.hold + self.gain * inputs[:, 0] * self.rho_scale).clip(-self.v_max, self.v_max)


class FarReelMethod:
    name = "far-reel"
    label = "far reel (a plugin)"

    def policy(self, params, task):
        return DecentralisedPolicy([FarReel(params, 600.0)] * params.n_robots, frame="world")


METHOD = FarReelMethod()
'''


def install(root: Path, entry: str = "far-reel = far_reel:METHOD", body: str = PLUGIN) -> Path:
    """The plugin as pip would leave it: the module and a dist-info naming its entry point."""
    (root / "far_reel.py").write_text(textwrap.dedent(body))
    info = root / "far_reel-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: far-reel\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[cable_mj.methods]\n{entry}\n")
    return root


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(install(tmp_path)))
    monkeypatch.delitem(sys.modules, "far_reel", raising=False)  # each test's own copy
    methods.registry.cache_clear()
    yield tmp_path
    methods.registry.cache_clear()


def test_a_plugin_is_a_method_like_a_built_in_one(plugin):
    from cable_mj.physics.params import CableParams
    from cable_mj.reports import ladder, study

    found = methods.get("far-reel")
    assert found.plugin == "far-reel" and found.kind == methods.DECENTRALISED and not found.takes_file
    assert "far-reel" in ladder.default_rows() and study.label("far-reel") == "far reel (a plugin)"
    assert methods.load_policy("far-reel", CableParams(n_robots=4)).n_robots == 4
    with pytest.raises(CableMJError, match="takes no controller file"):
        methods.load_policy("far-reel", CableParams(), plugin / "x.json")


def test_the_command_line_lists_and_scores_a_plugin(plugin):
    """In a fresh process, as a user runs it: the entry point is all it takes."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin), *sys.path])}
    listed = subprocess.run(
        [sys.executable, "-m", "cable_mj.cli", "methods"], env=env, capture_output=True, text=True, check=True
    ).stdout
    assert any(line.startswith("far-reel ") and "[plugin: far-reel]" in line for line in listed.splitlines())
    episodes = ["--robots", "3", "--episodes", "3", "--backend", "twin"]
    out = plugin / "far.json"
    cli = [sys.executable, "-m", "cable_mj.cli", "evaluate", "--method", "far-reel", *episodes, "--json", str(out)]
    subprocess.run(cli, env=env, check=True, capture_output=True)
    report = json.loads(out.read_text())
    baseline = plugin / "baseline.json"  # the same rule, built in: the same scores
    assert main(["evaluate", "--method", "baseline", *episodes, "--json", str(baseline)]) == 0
    expected = json.loads(baseline.read_text())
    assert report["method"] == "far-reel" and report["n"] == 3
    assert [e["success"] for e in report["episodes"]] == [e["success"] for e in expected["episodes"]]
    assert report["mean_cost"] == pytest.approx(expected["mean_cost"], rel=1e-9)


def test_a_broken_or_clashing_plugin_is_skipped_with_a_warning(tmp_path, monkeypatch):
    install(
        tmp_path,
        entry="broken = far_reel:NOTHING\nclash = far_reel:CLASH",
        body=PLUGIN + "\nclass Clash(FarReelMethod):\n    name = 'gfs'\n\n\nCLASH = Clash()\n",
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "far_reel", raising=False)
    methods.registry.cache_clear()
    try:
        with pytest.warns(UserWarning) as caught:
            registry = methods.registry()
        messages = " ".join(str(w.message) for w in caught)
        assert "'broken'" in messages and "is taken" in messages
        assert registry["gfs"].plugin is None and "broken" not in registry
    finally:
        methods.registry.cache_clear()
