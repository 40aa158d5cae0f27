"""No loader runs what a file holds: each loader of a user-given file (checkpoints of every
trainer, Q-tables, sweep run folders) meets files whose unpickling would create a marker file,
refuses them in one line, and the marker never appears. And the sweep's own checks: arguments,
the folder lock, a worker's error, the digests of a run's files."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import hostile
import numpy as np
import pytest
import torch

from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import SHIPPED_DIR
from cable_mj.io.outputs import OutputFile
from cable_mj.methods.gfs import ga as gfs
from cable_mj.methods.ppo import learner as ppo
from cable_mj.methods.qlearn import learner as qlearning
from cable_mj.physics.params import CableParams
from cable_mj.reports import sweep
from cable_mj.reports.sweep_files import DamagedRun, RunSpec, load_run, safe_text

SRC = Path(__file__).resolve().parents[1] / "src" / "cable_mj"
KINDS = ("pickle", "torch", "npz")


@pytest.fixture
def planted(tmp_path, monkeypatch):
    """Make a planted file of a kind in tmp_path (the marker lands in the working directory)."""
    monkeypatch.chdir(tmp_path)

    def make(name: str, kind: str) -> Path:
        path = tmp_path / name
        path.write_bytes(hostile.pickled_file(kind)(tmp_path))
        return path

    yield make
    assert not (tmp_path / hostile.MARKER).exists(), "a loader ran the file's content"


def test_no_source_file_can_unpickle_or_evaluate():
    risky = re.compile(
        r"import (c?pickle|marshal|shelve|dill|joblib)|from (c?pickle|marshal|shelve) import|"
        r"pickle\.loads?\(|torch\.load\(|weights_only\s*=\s*False|allow_pickle\s*=\s*True|"
        r"\beval\(|\bexec\(|yaml\.(unsafe_)?load\(|__reduce__"
    )
    found = [
        f"{p.relative_to(SRC)}:{n}"
        for p in SRC.rglob("*.py")
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if risky.search(line)
    ]
    assert found == []


def test_the_marker_is_real():
    """The planted files do run code when unpickled (so the tests below can fail)."""
    import io
    import pickle

    root = Path.cwd()
    payload = hostile.pickled_file("pickle")(root)
    try:
        pickle.loads(payload)
        assert (root / hostile.MARKER).exists()
    finally:
        (root / hostile.MARKER).unlink(missing_ok=True)
    del io


@pytest.mark.parametrize("kind", KINDS)
def test_ppo_checkpoints_are_refused(planted, kind):
    cfg = ppo.PPOConfig(num_envs=8, num_steps=8, minibatch_size=64, val_targets=1)
    agent = ppo.Agent(cfg)
    with pytest.raises(CableMJError, match="checkpoint"):
        ppo.load_checkpoint(planted("run.ckpt.npz", kind), cfg, agent, torch.optim.Adam(agent.parameters()))


@pytest.mark.parametrize("kind", KINDS)
def test_ga_and_q_learning_checkpoints_are_refused(planted, kind):
    params = CableParams(n_robots=3)
    with pytest.raises(CableMJError, match="checkpoint"):
        gfs.load_checkpoint(planted("ga.ckpt.npz", kind), gfs.GAConfig(robots=3), params)
    with pytest.raises(CableMJError, match="checkpoint"):
        qlearning.load_checkpoint(planted("q.ckpt.npz", kind), qlearning.QConfig.for_team(3), params)


@pytest.mark.parametrize("kind", KINDS)
def test_q_tables_beside_a_controller_are_refused(planted, kind, tmp_path):
    shutil.copy(SHIPPED_DIR / "qlearn3.json", tmp_path / "c.json")
    planted("c.table.npz", kind)
    with pytest.raises(CableMJError, match="greedy table file"):
        qlearning.table_policy_from_file(tmp_path / "c.json", CableParams(n_robots=3))


@pytest.mark.parametrize("kind", KINDS)
def test_a_sweep_run_never_loads_a_planted_checkpoint(planted, kind, tmp_path):
    """checkpoint.pt (the old name) is never read; checkpoint.npz is read as data and refused."""
    spec = RunSpec("ppo", 3, "reach", 0)
    folder = spec.folder(tmp_path / "sw")
    folder.mkdir(parents=True)
    planted(str(folder.relative_to(tmp_path) / "checkpoint.pt"), kind)
    planted(str(folder.relative_to(tmp_path) / "checkpoint.npz"), kind)
    with pytest.raises(CableMJError, match="checkpoint"):
        sweep.run_one(spec, str(tmp_path / "sw"), "tiny")


def test_a_checkpoint_round_trips_as_data(tmp_path):
    """What save_checkpoint writes, load_checkpoint restores exactly (network and Adam state)."""
    cfg = ppo.PPOConfig(num_envs=8, num_steps=8, minibatch_size=64, val_targets=1)
    torch.manual_seed(0)
    agent = ppo.Agent(cfg)
    optimiser = torch.optim.Adam(agent.parameters(), lr=1e-3)
    _, logp, _, value = agent.act(torch.rand(5, 4))
    (logp.sum() + value.sum()).backward()  # a gradient (so Adam state) for every parameter
    optimiser.step()
    run = ppo.Run(update=1, env_steps=64, curve=[{"update": 1}], commit="x")
    ppo.save_checkpoint(tmp_path / "c.npz", cfg, agent, optimiser, run)
    fresh = ppo.Agent(cfg)
    fresh_opt = torch.optim.Adam(fresh.parameters(), lr=1e-3)
    assert ppo.load_checkpoint(tmp_path / "c.npz", cfg, fresh, fresh_opt) == run
    for a, b in zip(agent.state_dict().values(), fresh.state_dict().values()):
        assert torch.equal(a, b)
    for p, q in zip(agent.parameters(), fresh.parameters()):
        assert all(torch.equal(optimiser.state[p][k], fresh_opt.state[q][k]) for k in ppo.ADAM_STATE)
    with np.load(tmp_path / "c.npz", allow_pickle=False) as data:  # no object arrays in it
        assert all(data[k].dtype != object for k in data.files)


def test_a_ppo_checkpoint_with_nan_weights_is_refused(tmp_path):
    cfg = ppo.PPOConfig(num_envs=8, num_steps=8, minibatch_size=64, val_targets=1)
    agent = ppo.Agent(cfg)
    optimiser = torch.optim.Adam(agent.parameters())
    with torch.no_grad():
        agent.log_std.fill_(float("nan"))
    ppo.save_checkpoint(tmp_path / "c.npz", cfg, agent, optimiser, ppo.Run())
    with pytest.raises(CableMJError, match=r"c.npz: agent.log_std holds NaN"):
        ppo.load_checkpoint(tmp_path / "c.npz", cfg, ppo.Agent(cfg), optimiser)


# -- the sweep's checks, all before Ray starts ---------------------------------------------------------


def test_a_second_sweep_on_a_held_folder_is_refused(tmp_path):
    lock = OutputFile(tmp_path / "sw" / ".sweep", "sweep")
    lock.acquire()
    try:
        with pytest.raises(CableMJError, match="being written by another cable-mj run"):
            sweep.run_sweep(sweep.specs(["gfs"], [3], ["reach"], 1), tmp_path / "sw", "tiny")
    finally:
        lock.release()


def test_addresses():
    assert sweep.check_address(None) is None and sweep.check_address("auto") is None
    assert sweep.check_address("10.0.0.2:6379") == ("10.0.0.2", 6379)
    assert sweep.check_address("ray://head.example:10001") == ("head.example", 10001)
    assert sweep.check_address("[::1]:6379") == ("::1", 6379)
    for bad in ("10.0.0.2", "host:0", "host:65536", "http://host:1", "host:1/x", "a b:1", ""):
        with pytest.raises(CableMJError, match="--address"):
            sweep.check_address(bad)
    with pytest.raises(CableMJError, match=r"cannot reach the Ray cluster at 127.0.0.1:1 \(Connection refused"):
        sweep.check_reachable("127.0.0.1:1", ("127.0.0.1", 1))


def test_a_worker_error_is_one_line_naming_the_run():
    class RayTaskError(Exception):  # what ray.get raises: the worker's exception as .cause
        def __init__(self, cause):
            super().__init__("Traceback (most recent call last):\n  File ...\n" + str(cause))
            self.cause = cause

    spec = RunSpec("ppo", 3, "reach", 1)
    err = sweep._failure(spec, RayTaskError(CableMJError("checkpoint x is truncated")))
    assert str(err) == "run ppo N=3 reach seed 1: checkpoint x is truncated"
    err = sweep._failure(spec, RayTaskError(KeyError("q")))
    assert str(err) == "run ppo N=3 reach seed 1 failed (KeyError: 'q')" and "\n" not in str(err)


# -- a run folder's digests ------------------------------------------------------------------------------


def test_a_sound_run_loads_and_any_change_is_caught(tmp_path):
    spec = {"method": "gfs", "n_robots": 3, "task": "reach", "seed": 0}
    folder = tmp_path / "gfs/n3/reach/seed0"
    hostile._run_files(folder, spec)
    run = load_run(folder, tmp_path, sweep.sweep_methods(), sweep.BUDGETS)
    assert run["test"]["successes"] == 1 and run["config"]["budget"] == "tiny" and run["curve"][0]["success"] == 0.5
    assert len(run["episodes"]) == 4
    for name in ("controller.json", "episodes.json", "curve.json", "config.json"):
        original = (folder / name).read_bytes()
        (folder / name).write_bytes(original + b" ")
        with pytest.raises(DamagedRun, match=f"{name} does not match the digest"):
            load_run(folder, tmp_path, sweep.sweep_methods(), sweep.BUDGETS)
        (folder / name).write_bytes(original)
    doc = json.loads((folder / "metrics.json").read_text())
    doc["test"]["successes"] = 4
    (folder / "metrics.json").write_text(json.dumps(doc))
    with pytest.raises(DamagedRun, match="does not match its digest"):
        load_run(folder, tmp_path, sweep.sweep_methods(), sweep.BUDGETS)


def test_a_run_trained_from_a_tree_with_changes_loads_and_a_forged_commit_does_not(tmp_path):
    """git_commit() marks a tree with uncommitted changes "+dirty"; a sweep run there is sound."""
    spec = {"method": "gfs", "n_robots": 3, "task": "reach", "seed": 0}
    folder = tmp_path / "gfs/n3/reach/seed0"
    for commit in ("abc1234+dirty", "unknown"):
        hostile._run_files(folder, spec, commit=commit)
        assert load_run(folder, tmp_path, sweep.sweep_methods(), sweep.BUDGETS)["config"]["commit"] == commit
    for commit in ("abc1234+", "+dirty", "unknown+dirty", "<b>x</b>"):
        hostile._run_files(folder, spec, commit=commit)
        with pytest.raises(DamagedRun, match="names no commit"):
            load_run(folder, tmp_path, sweep.sweep_methods(), sweep.BUDGETS)


def test_the_commit_a_run_records_is_one_the_run_check_reads():
    import re

    from cable_mj.io.controller_files import COMMIT_PATTERN, git_commit

    assert re.fullmatch(COMMIT_PATTERN, git_commit())


def test_text_from_a_run_folder_cannot_write_markup():
    assert safe_text("<img src=x onerror=alert(1)>|`x`\n") == "?img src=x onerror=alert(1)???x??"
    assert safe_text("ppo/n3/reach/seed0: curve.json is missing") == "ppo/n3/reach/seed0: curve.json is missing"


def test_a_port_that_is_not_a_ray_cluster_is_refused():
    """Something answers TCP (as a proxy might) but no GCS: refused before ray.init would retry."""
    import socket

    pytest.importorskip("ray")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    address = f"127.0.0.1:{server.getsockname()[1]}"
    try:
        sweep.check_reachable(address, ("127.0.0.1", server.getsockname()[1]))
        with pytest.raises(CableMJError, match=f"Ray cluster at {address}|Ray cluster answers at {address}"):
            sweep.check_gcs(address)
    finally:
        server.close()
